// s³ + s² + s + 10 is not Hurwitz (1·1 < 10): the integral gain is too large for the others.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    gains = [10.0, 1.0, 1.0],
    integral = true,
)]
pub struct Pendulum;

fn main() {}
