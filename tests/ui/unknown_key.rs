// A misspelled key gets "did you mean".
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1], g = [0.0, 1.0], output = [x1],
    operating_piont = [0.0, 0.0],
)]
pub struct Oscillator;

fn main() {}
