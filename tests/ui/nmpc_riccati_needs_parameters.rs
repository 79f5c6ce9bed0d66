// `terminal = riccati` is computed at compile time: the parameters need values.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -(g / l) * x1.sin()], g = [0.0, 1.0], output = [x1])]
#[mpc::nonlinear_mpc(sample_time = 0.05, horizon = 10, q = [10.0, 1.0], r = [0.1], terminal = riccati)]
pub struct Pendulum {
    pub g: f64,
    pub l: f64,
}

fn main() {}
