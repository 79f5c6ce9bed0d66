// A_c = 1000, sample_time = 1: e^1000 overflows f64.
#[mpc::linear_mpc(a_c = [[1000.0]], b_c = [[1.0]], sample_time = 1.0, q = [[1.0]], r = [[1.0]], horizon = 5)]
pub struct Plant;

fn main() {}
