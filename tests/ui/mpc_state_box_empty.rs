#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]], horizon = 10, u_min = [-1.0], u_max = [1.0], x_max = [3.0, 0.5], x0_min = [-2.0, 0.4], x0_max = [2.0, 0.3])]
pub struct Plant;

fn main() {}
