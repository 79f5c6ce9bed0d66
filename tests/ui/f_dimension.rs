// f needs one entry per state.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2], g = [0.0, 1.0], output = [x1])]
pub struct Short;

fn main() {}
