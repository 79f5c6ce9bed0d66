// With struct-field parameters the drift −(g/l) sin 1 at x* = (1, 0) is not zero for any g ≠ 0.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [1.0, 0.0],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

fn main() {}
