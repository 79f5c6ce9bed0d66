//! The terminal equality x(N) = x_r (2.117) holds in the prediction whatever the other options:
//! with prestabilisation (u = −K̃x̃ + v, the QP in v) and a reference whose steady input u_r is
//! not zero, the predicted x(N) of the open-loop model under the returned sequence is x_r.
#![allow(clippy::needless_range_loop)]

use mpc::controller::MpcStatus;

/// A damped mass: x_r = (1, 0) is held by u_r = 0.5.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 25,
    x_ref = [1.0, 0.0], u_ref = [0.5], terminal = equality, prestabilize = true,
)]
pub struct EqPre;

/// The same without prestabilisation (the reference answer).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 25,
    x_ref = [1.0, 0.0], u_ref = [0.5], terminal = equality,
)]
pub struct EqPlain;

fn predict(u_seq: &[f64], x0: [f64; 2]) -> [f64; 2] {
    let (a, b) = (EqPlain::A, EqPlain::B);
    let mut x = x0;
    for u in u_seq {
        x = [
            a[0] * x[0] + a[1] * x[1] + b[0] * u,
            a[2] * x[0] + a[3] * x[1] + b[1] * u,
        ];
    }
    x
}

#[test]
fn prestabilised_terminal_equality_reaches_a_reference_with_nonzero_input() {
    for x0 in [[0.0, 0.0], [0.3, -0.2], [1.0, 0.0]] {
        let mut pre = EqPreMpc::new();
        let mut plain = EqPlainMpc::new();
        assert_eq!(pre.step(&x0).unwrap().status, MpcStatus::Solved);
        assert_eq!(plain.step(&x0).unwrap().status, MpcStatus::Solved);
        let (up, uq) = (pre.u_seq(), plain.u_seq());
        let xn = predict(&up, x0);
        assert!(
            (xn[0] - 1.0).abs() < 1e-8 && xn[1].abs() < 1e-8,
            "x0 = {x0:?}: predicted x(N) = {xn:?}"
        );
        // Same QP optimum in another parametrisation.
        for k in 0..up.len() {
            assert!(
                (up[k] - uq[k]).abs() < 1e-6,
                "u({k}): {} vs {}",
                up[k],
                uq[k]
            );
        }
    }
    // At the reference the sequence is u_r throughout.
    let mut pre = EqPreMpc::new();
    let s = pre.step(&[1.0, 0.0]).unwrap();
    assert!((s.u[0] - 0.5).abs() < 1e-9, "u = {}", s.u[0]);
}
