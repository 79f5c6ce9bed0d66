// x2 grows by 1.2 per step and y = x1 never sees it: (C, A) is not detectable.
#[mpc::linear_mpc(
    a = [[0.5, 0.0], [0.0, 1.2]],
    b = [[0.1], [0.1]],
    c = [[1.0, 0.0]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    horizon = 10,
    observer = kalman,
    process_noise = [1e-4, 1e-4],
    measurement_noise = [1e-2],
)]
pub struct Plant;

fn main() {}
