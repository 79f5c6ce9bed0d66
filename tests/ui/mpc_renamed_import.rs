// A renamed `linear_mpc` is not recognised by `control_affine`, so it expands on its own with
// `sample_time` and no model.
use mpc::linear_mpc as lmpc;

#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    poles = [-2.0, -3.0],
)]
#[lmpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30)]
pub struct Pendulum;

fn main() {}
