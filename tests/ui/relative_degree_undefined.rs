// The input never reaches the output: the relative degree is undefined.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [0.0, x1], g = [0.0, 1.0], output = [x1])]
pub struct Unreachable;

fn main() {}
