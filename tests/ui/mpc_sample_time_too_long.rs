// sample_time = 1e10 on the double integrator: A and B have entries of 1e10 and 5e19.
#[mpc::linear_mpc(
    a_c = [[0.0, 1.0], [0.0, 0.0]], b_c = [[0.0], [1.0]], sample_time = 1e10,
    q = diag(1.0, 1.0), r = [[1.0]], horizon = 10,
)]
pub struct Plant;

fn main() {}
