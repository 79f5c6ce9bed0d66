// The model is control-affine: the input enters only through g.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -x1 + u], g = [0.0, 1.0], output = [x1])]
pub struct NotAffine;

fn main() {}
