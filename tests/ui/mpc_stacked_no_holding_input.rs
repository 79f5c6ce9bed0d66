// x* = (1, 0.5) moves x1 at 0.5 whatever the input: no constant input holds it.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [1.0, 0.5],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30)]
pub struct Pendulum;

fn main() {}
