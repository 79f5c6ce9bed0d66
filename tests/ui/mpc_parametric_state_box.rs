// A model with struct-field parameters builds its QP at run time: the rows a box of states
// would prune are proved on the compile-time tables, so the box is refused there.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [0.0, 0.0],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 20, u_min = [-1.0], u_max = [1.0], x_min = [-1.0, -2.0], x_max = [1.0, 2.0], x0_min = [-0.5, -1.0], x0_max = [0.5, 1.0])]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

fn main() {}
