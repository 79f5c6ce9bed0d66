//! Models whose parameters are struct fields: `#[linear_mpc]` stacked on `#[control_affine]`
//! builds the condensed QP when the controller is constructed (`build_plain`, the same
//! condensing functions the compiler runs). Checked against the compile-time path on the same
//! model, and run-time synthesis against compile-time synthesis table by table.
#![allow(clippy::excessive_precision)]

use mpc::controller::{MpcError, MpcStatus};

/// The pendulum (2.150) with its parameters as fields; MPC on the linearisation at upright.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [PI, 0.0],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(
    sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 40,
    u_min = [-4.0], u_max = [4.0], x_min = [-1e30, -3.0], x_max = [1e30, 3.0],
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

/// The same with the parameter values written in (m = 1, l = 1, g = 9.81): compile-time path.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [PI, 0.0],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(
    sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 40,
    u_min = [-4.0], u_max = [4.0], x_min = [-1e30, -3.0], x_max = [1e30, 3.0],
)]
pub struct PendulumConst;

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn run_time_tables_equal_compile_time_tables() {
    let c = PendulumMpc::<f64>::new(&Pendulum {
        m: 1.0,
        l: 1.0,
        g: 9.81,
    })
    .unwrap();
    let (a, b) = c.model();
    assert!(max_diff(a, &PendulumConst::A) < 1e-13 && max_diff(b, &PendulumConst::B) < 1e-13);
    let d = max_diff(c.hessian(), &PendulumConst::H);
    assert!(d < 1e-9 * PendulumConst::H[0].abs(), "H differs by {d:e}");
}

#[test]
fn parametric_and_constant_controllers_agree_in_closed_loop() {
    let mut par = PendulumMpc::<f64>::new(&Pendulum {
        m: 1.0,
        l: 1.0,
        g: 9.81,
    })
    .unwrap();
    let mut cst = PendulumConstMpc::new();
    let pi = core::f64::consts::PI;
    let mut x = [pi + 0.2, 0.5];
    let mut saturated = 0;
    for k in 0..100 {
        let (a, b) = (par.step(&x).unwrap(), cst.step(&x).unwrap());
        assert_eq!((a.status, b.status), (MpcStatus::Solved, MpcStatus::Solved));
        assert!(
            (a.u[0] - b.u[0]).abs() < 1e-8,
            "step {k}: {} vs {}",
            a.u[0],
            b.u[0]
        );
        assert!(a.u[0].abs() <= 4.0);
        saturated += usize::from(a.u[0].abs() > 4.0 - 1e-9);
        // Nonlinear plant, input held over the sample.
        let h = 0.005;
        for _ in 0..10 {
            let acc = -9.81 * x[0].sin() + a.u[0];
            x = [x[0] + h * x[1], x[1] + h * acc];
        }
    }
    assert!(saturated > 0);
    assert!((x[0] - pi).abs() < 1e-3 && x[1].abs() < 1e-3, "{x:?}");
}

#[test]
fn other_parameter_values_give_another_controller() {
    // A heavier, longer pendulum: gravity torque m g l sin θ is larger, B smaller.
    let c = PendulumMpc::<f64>::new(&Pendulum {
        m: 2.0,
        l: 0.5,
        g: 9.81,
    })
    .unwrap();
    let (a, b) = c.model();
    assert!(a[2] > PendulumConst::A[2] && b[1] > PendulumConst::B[1]);
    let mut c = c;
    let s = c.step(&[core::f64::consts::PI + 0.1, 0.0]).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
}

#[test]
fn invalid_parameters_are_a_setup_error_not_a_panic() {
    for p in [
        Pendulum {
            m: 0.0,
            l: 1.0,
            g: 9.81,
        },
        Pendulum {
            m: 1.0,
            l: 1.0,
            g: f64::NAN,
        },
        Pendulum {
            m: 1.0,
            l: 0.0,
            g: 9.81,
        },
    ] {
        match PendulumMpc::<f64>::new(&p) {
            Err(MpcError::Setup(_)) => {}
            other => panic!("expected a setup error, got {:?}", other.map(|_| ())),
        }
    }
}

#[test]
fn f32_parametric_controller() {
    let mut c = PendulumMpc::<f32>::new(&Pendulum {
        m: 1.0,
        l: 1.0,
        g: 9.81,
    })
    .unwrap();
    let s = c.step(&[core::f32::consts::PI + 0.1, 0.0]).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
    assert!(s.u[0].abs() <= 4.0);
}
