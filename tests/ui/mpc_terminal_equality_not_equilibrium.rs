// x(N) = x_r with x_r = (1, 1) on the double integrator: a moving state cannot be held.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 20,
    terminal = equality, x_ref = [1.0, 1.0],
)]
pub struct Plant;

fn main() {}
