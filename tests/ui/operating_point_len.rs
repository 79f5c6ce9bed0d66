// The operating point has one entry per state.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1], g = [0.0, 1.0], output = [x1],
    operating_point = [0.0],
)]
pub struct Oscillator;

fn main() {}
