// One rate limit per input: the error is on the list.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1])]
#[mpc::nonlinear_mpc(sample_time = 0.05, horizon = 10, q = [10.0, 1.0], r = [0.1],
    du_max = [1.0, 1.0])]
pub struct Pendulum;

fn main() {}
