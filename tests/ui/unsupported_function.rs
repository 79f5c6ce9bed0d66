// An unsupported function names the supported ones.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -x1.sinh()], g = [0.0, 1.0], output = [x1])]
pub struct Hyperbolic;

fn main() {}
