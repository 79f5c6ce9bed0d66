// A process-noise covariance with a negative eigenvalue (−1).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    c = [[1.0, 0.0]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    horizon = 10,
    observer = kalman,
    process_noise = [[1.0, 2.0], [2.0, 1.0]],
    measurement_noise = [1e-2],
)]
pub struct Plant;

fn main() {}
