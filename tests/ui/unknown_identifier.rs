// An identifier that is neither a state nor a parameter: did you mean.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -(g / L) * x1.sin()], g = [0.0, 1.0], output = [x1],
)]
pub struct Pendulum {
    pub l: f64,
    pub g: f64,
}

fn main() {}
