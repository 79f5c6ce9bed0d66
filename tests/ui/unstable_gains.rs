// Gains given directly must give a stable error polynomial.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    gains = [-1.0, 2.0],
)]
pub struct Pendulum;

fn main() {}
