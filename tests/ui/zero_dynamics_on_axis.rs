// The hanging cart-pole with the cart position as output: its zero dynamics (the pendulum,
// θ̈ = −(g/l) sin θ) have the eigenvalues ±4.43i, on the imaginary axis. Not asymptotically
// stable, so refused unless allowed; the conjugate pair is printed once.
#[mpc::control_affine(
    state = [p, th, vp, vth], input = [u],
    f = [vp, vth, 0.0, -(9.81 / 0.5) * th.sin()],
    g = [0.0, 0.0, 1.0, -th.cos() / 0.5],
    output = [p],
    operating_point = [0.0, 0.0, 0.0, 0.0],
)]
pub struct HangingCartPole;

fn main() {}
