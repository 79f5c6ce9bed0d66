// Unstable zero dynamics at the operating point are refused unless allowed.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x1, 0.0], g = [1.0, 1.0], output = [x2],
    operating_point = [0.0, 0.0],
)]
pub struct NonMinimumPhase;

fn main() {}
