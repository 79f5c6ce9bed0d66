// A noiseless measurement (V = 0) makes C P Cᵀ + V singular: V must be positive definite.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    c = [[1.0, 0.0]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    horizon = 10,
    observer = kalman,
    process_noise = [1e-4, 1e-4],
    measurement_noise = [0.0],
)]
pub struct Plant;

fn main() {}
