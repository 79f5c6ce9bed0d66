// `normal_form_mpc` refuses unstable zero dynamics, as the law does.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x1, 0.0], g = [1.0, 1.0], output = [x2],
    operating_point = [0.0, 0.0],
)]
#[mpc::normal_form_mpc(sample_time = 0.1, horizon = 10, q = [1.0], r = [1.0])]
pub struct NonMinimumPhase;

fn main() {}
