#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]], horizon = 10, u_mni = [-1.0])]
pub struct Plant;

fn main() {}
