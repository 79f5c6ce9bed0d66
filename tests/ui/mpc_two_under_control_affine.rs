// Only one MPC is compiled from a `control_affine` model.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30)]
#[mpc::linear_mpc(sample_time = 0.1, q = diag(1.0, 1.0), r = [[0.1]], horizon = 10)]
pub struct Pendulum;

fn main() {
    let _ = PendulumMpc::<f64>::new();
}
