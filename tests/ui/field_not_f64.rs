// The struct's fields are the parameters, and they are f64.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -k * x1], g = [0.0, 1.0], output = [x1])]
pub struct Spring {
    pub k: f32,
}

fn main() {}
