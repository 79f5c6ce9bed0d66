// The Kalman filter estimates x from y = Cx: without `c` there is nothing to measure.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    horizon = 10,
    observer = kalman,
    process_noise = [1e-4, 1e-4],
    measurement_noise = [1e-2],
)]
pub struct Plant;

fn main() {}
