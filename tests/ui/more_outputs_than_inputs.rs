// More outputs than inputs: the decoupling matrix is not square, refused with the reason.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, 0.0], g = [0.0, 1.0], output = [x1, x2],
)]
pub struct Overdetermined;

fn main() {}
