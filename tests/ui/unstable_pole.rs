// Desired poles of the outer loop must be stable.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1], g = [0.0, 1.0], output = [x1],
    poles = [-1.0, 2.0],
)]
pub struct Oscillator;

fn main() {}
