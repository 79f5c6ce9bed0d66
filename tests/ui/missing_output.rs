// The outputs to linearise are required in the general form.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -x1], g = [0.0, 1.0])]
pub struct NoOutput;

fn main() {}
