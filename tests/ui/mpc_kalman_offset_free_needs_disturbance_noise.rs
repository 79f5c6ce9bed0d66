// With offset_free the filter estimates the input disturbance too and needs its covariance.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    c = [[1.0, 0.0]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    horizon = 10,
    y_ref = [0.5],
    offset_free = true,
    observer = kalman,
    process_noise = [1e-4, 1e-4],
    measurement_noise = [1e-2],
)]
pub struct Plant;

fn main() {}
