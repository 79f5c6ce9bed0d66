// The attribute goes on a struct.
#[mpc::control_affine(state = [x1], input = [u], f = [x1], g = [1.0], output = [x1])]
pub enum Model {
    A,
}

fn main() {}
