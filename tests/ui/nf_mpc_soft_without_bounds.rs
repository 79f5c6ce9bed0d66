// `soft_penalty` softens output bounds: without `y_min`/`y_max` there is nothing to soften.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, 0.0], g = [0.0, 1.0], output = [x1])]
#[mpc::normal_form_mpc(sample_time = 0.1, horizon = 10, q = [1.0, 1.0], r = [1.0], soft_penalty = 1e4)]
pub struct NothingToSoften;

fn main() {}
