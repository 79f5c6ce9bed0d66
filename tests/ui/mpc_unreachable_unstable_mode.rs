// x2 grows by 10 % per step and the input does not reach it: no MPC can stabilise this plant.
#[mpc::linear_mpc(
    a = [[0.9, 0.0], [0.0, 1.1]], b = [[1.0], [0.0]],
    q = diag(1.0, 1.0), r = [[1.0]], horizon = 10, terminal = none,
)]
pub struct Plant;

fn main() {}
