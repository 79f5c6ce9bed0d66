// `soft_penalty` softens state bounds: without any it is refused, on its value.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1])]
#[mpc::nonlinear_mpc(sample_time = 0.05, horizon = 10, q = [10.0, 1.0], r = [0.1],
    u_min = [-3.0], u_max = [3.0], soft_penalty = 1e3)]
pub struct Pendulum;

fn main() {}
