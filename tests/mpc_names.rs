//! Names of states, inputs and outputs as run-time constants (`state_names`, …; issue 17.5):
//! declared, defaulted, and inherited from a stacked `control_affine` model.

/// A cart with named states and input.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.5), r = [[0.1]], horizon = 5, u_min = [-1.0], u_max = [1.0],
    state_names = ["position", "velocity"], input_names = ["force"], output_names = ["p"],
)]
pub struct Cart;

/// The same without names: `x1`, `x2`, `u1`, no outputs.
#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 0.5), r = [[0.1]], horizon = 5)]
pub struct Plain;

/// A pendulum whose MPC inherits its state names and renames the input.
#[mpc::control_affine(
    state = [theta, omega], input = [u],
    f = [omega, -9.81 * theta.sin()],
    g = [0.0, 1.0],
    output = [theta],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 10, u_min = [-5.0], u_max = [5.0], input_names = ["torque"])]
pub struct Pendulum;

#[test]
fn declared_names_are_constants() {
    assert_eq!(Cart::STATE_NAMES, ["position", "velocity"]);
    assert_eq!(Cart::INPUT_NAMES, ["force"]);
    assert_eq!(Cart::OUTPUT_NAMES, ["p"]);
}

#[test]
fn default_names_are_numbered() {
    assert_eq!(Plain::STATE_NAMES, ["x1", "x2"]);
    assert_eq!(Plain::INPUT_NAMES, ["u1"]);
    assert_eq!(Plain::OUTPUT_NAMES.len(), 0);
}

#[test]
fn a_stacked_mpc_inherits_the_model_names() {
    assert_eq!(Pendulum::STATE_NAMES, ["theta", "omega"]);
    assert_eq!(Pendulum::INPUT_NAMES, ["torque"]);
    // The controller still works (names change nothing numerically).
    let s = PendulumMpc::new().step(&[0.2, 0.0]).unwrap();
    assert!(s.status.is_solved() && s.u[0].abs() <= 5.0);
}
