#[mpc::linear_mpc(a = [[1.0, 0.1]], b = [[0.005]], q = [[1.0]], r = [[0.1]], horizon = 10)]
pub struct Plant;

fn main() {}
