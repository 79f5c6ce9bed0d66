// `#[linear_mpc]` above `#[control_affine]` expands first and cannot see the model: the order is
// the error, said on the `control_affine` below it.
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30)]
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    poles = [-2.0, -3.0],
)]
pub struct Pendulum;

fn main() {
    let _ = PendulumMpc::<f64>::new();
}
