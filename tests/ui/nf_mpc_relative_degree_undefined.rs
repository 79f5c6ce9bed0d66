// `normal_form_mpc` needs a well-defined relative degree, as the law does.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [0.0, x1], g = [0.0, 1.0], output = [x1])]
#[mpc::normal_form_mpc(sample_time = 0.1, horizon = 10, q = [1.0, 1.0], r = [1.0])]
pub struct Unreachable;

fn main() {}
