// 1/(s − 10) sampled at 0.1 s: A = e, so A^50 ≈ 5e21 and H is numerically singular.
#[mpc::linear_mpc(a_c = [[10.0]], b_c = [[1.0]], sample_time = 0.1, q = [[1.0]], r = [[1.0]], horizon = 50, terminal = none)]
pub struct Unstable;

fn main() {}
