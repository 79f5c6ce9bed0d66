// A = 1e30: the Riccati equation cannot be solved in f64 (P grows like A²).
#[mpc::linear_mpc(a = [[1e30]], b = [[1.0]], q = [[1.0]], r = [[1.0]], horizon = 5)]
pub struct Plant;

fn main() {}
