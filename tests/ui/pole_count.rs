// The number of poles must match the relative degree.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    poles = [-1.0, -2.0, -3.0],
)]
pub struct Pendulum;

fn main() {}
