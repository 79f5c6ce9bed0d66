// g is n×m: one column per input.
#[mpc::control_affine(
    state = [x1, x2], input = [u1, u2], f = [x2, 0.0], g = [0.0, 1.0], output = [x1, x2],
)]
pub struct TwoInputs;

fn main() {}
