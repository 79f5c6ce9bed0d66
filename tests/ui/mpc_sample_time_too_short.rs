// sample_time = 1e-300: the discrete model is A = I, B ≈ 1e-300 (numerically uncontrollable).
#[mpc::linear_mpc(
    a_c = [[0.0, 1.0], [0.0, 0.0]], b_c = [[0.0], [1.0]], sample_time = 1e-300,
    q = diag(1.0, 1.0), r = [[1.0]], horizon = 10,
)]
pub struct Plant;

fn main() {}
