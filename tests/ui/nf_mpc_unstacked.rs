// `normal_form_mpc` alone has no model: it must sit under `#[control_affine]`.
#[mpc::normal_form_mpc(sample_time = 0.1, horizon = 10, q = [1.0, 1.0], r = [1.0])]
pub struct Alone;

fn main() {}
