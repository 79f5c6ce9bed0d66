// The pendulum held at 1 rad by an MPC on its linearisation, `operating_input` omitted: u* = 0
// does not hold x* (gravity needs 9.81 sin 1), so the drift is refused and the holding input
// suggested. The controller type still exists (a stub): one error, no cascade.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [1.0, 0.0],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30)]
pub struct Pendulum;

fn main() {
    let _ = PendulumMpc::<f64>::new();
}
