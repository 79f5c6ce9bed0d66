#[mpc::linear_mpc(q = diag(1.0, 1.0), r = [[0.1]], horizon = 10)]
pub struct Plant;

fn main() {}
