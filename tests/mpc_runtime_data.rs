//! Issue 15.2, 15.3, 15.5: the predicted state trajectory, the reference preview and the
//! unstable modes an MPC cannot act on.
#![allow(clippy::needless_range_loop)] // (index arithmetic of the condensed matrices)

use mpc::controller::{MpcError, MpcStatus};

/// The cart–pendulum (x = [p, ṗ, φ, φ̇], u = F) at 20 ms, N = 40, |F| ≤ 5, |φ| ≤ 0.1, with a
/// state reference per stage.
#[mpc::linear_mpc(
    a_c = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -0.981, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 21.582, 0.0]],
    b_c = [[0.0], [1.0], [0.0], [-2.0]],
    sample_time = 0.02,
    q = diag(10.0, 0.1, 10.0, 0.1), r = [[0.01]], horizon = 40,
    u_min = [-5.0], u_max = [5.0],
    x_min = [-1e30, -1e30, -0.1, -1e30], x_max = [1e30, 1e30, 0.1, 1e30],
    preview = true,
)]
pub struct CartPole;

const NX: usize = 4;
const N: usize = 40;

fn next(x: &[f64; NX], u: f64) -> [f64; NX] {
    let mut n = [0.0; NX];
    for i in 0..NX {
        for j in 0..NX {
            n[i] += CartPole::A[i * NX + j] * x[j];
        }
        n[i] += CartPole::B[i] * u;
    }
    n
}

/// The predicted states are X = Āx(0) + B̄U with the emitted Ā, B̄ (terminal indexing:
/// x(1..N)), and x(1) is the plant's next state under the applied input.
#[test]
fn predicted_states_are_the_condensed_prediction() {
    let mut c = CartPoleMpc::new();
    let x0 = [0.4, -0.2, 0.05, 0.1];
    let s = c.step(&x0).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
    let xs = c.predicted_states(&x0);
    let u = c.u_seq();
    assert_eq!(xs[0], x0);
    for k in 0..N {
        for i in 0..NX {
            let row = k * NX + i;
            let mut p = 0.0;
            for j in 0..NX {
                p += CartPole::A_BAR[row * NX + j] * x0[j];
            }
            for j in 0..N {
                p += CartPole::B_BAR[row * N + j] * u[j];
            }
            assert!(
                (xs[k + 1][i] - p).abs() <= 1e-9 * (1.0 + p.abs()),
                "x({})[{i}]",
                k + 1
            );
        }
    }
    let x1 = next(&x0, s.u[0]);
    for i in 0..NX {
        assert!((xs[1][i] - x1[i]).abs() < 1e-12);
    }
    // The plan meets the pendulum's bound at every predicted stage.
    assert!(xs.iter().all(|x| x[2].abs() <= 0.1 + 1e-7));
}

/// A preview whose references are all x_r is the step with the reference x_r.
#[test]
fn a_constant_preview_is_the_step_with_that_reference() {
    let xr = [0.3, 0.0, 0.0, 0.0];
    let x0 = [0.0, 0.1, 0.02, -0.05];
    let mut a = CartPoleMpc::new();
    a.set_reference(&xr, &[0.0]).unwrap();
    let sa = a.step(&x0).unwrap();
    let mut b = CartPoleMpc::new();
    let sb = b.step_with_preview(&x0, &[xr; N]).unwrap();
    assert_eq!(sa.status, MpcStatus::Solved);
    assert_eq!(sb.status, MpcStatus::Solved);
    let (ua, ub) = (a.u_seq(), b.u_seq());
    for k in 0..N {
        assert!(
            (ua[k] - ub[k]).abs() < 1e-9,
            "u({k}): {} vs {}",
            ua[k],
            ub[k]
        );
    }
}

/// The preview plan minimises the preview's cost Σ_{k<N} (x_k − r_k)ᵀQ(x_k − r_k) + uᵀRu +
/// (x_N − r_N)ᵀP(x_N − r_N) over the feasible set: no lower than any other feasible plan's, here
/// the plan for the constant reference r_1 (same constraints, a different cost).
#[test]
fn the_preview_plan_minimises_the_preview_cost() {
    let refs: [[f64; NX]; N] =
        core::array::from_fn(|k| [0.2 * (2.4 * (k + 1) as f64 * 0.02).sin(), 0.0, 0.0, 0.0]);
    let x0 = [0.0; NX];
    let q = [10.0, 0.1, 10.0, 0.1];
    let cost = |u: &[f64; N]| {
        let mut x = x0;
        let mut j = 0.0;
        for k in 0..N {
            j += 0.01 * u[k] * u[k];
            x = next(&x, u[k]);
            let d: [f64; NX] = core::array::from_fn(|i| x[i] - refs[k][i]);
            if k + 1 < N {
                j += (0..NX).map(|i| q[i] * d[i] * d[i]).sum::<f64>();
            } else {
                for i in 0..NX {
                    for l in 0..NX {
                        j += d[i] * CartPole::P[i * NX + l] * d[l];
                    }
                }
            }
        }
        j
    };
    let mut a = CartPoleMpc::new();
    assert_eq!(
        a.step_with_preview(&x0, &refs).unwrap().status,
        MpcStatus::Solved
    );
    let mut b = CartPoleMpc::new();
    b.set_reference(&refs[0], &[0.0]).unwrap();
    assert_eq!(b.step(&x0).unwrap().status, MpcStatus::Solved);
    let (ja, jb) = (cost(&a.u_seq()), cost(&b.u_seq()));
    assert!(ja <= jb * (1.0 + 1e-9), "{ja} vs {jb}");
    assert!(ja < 0.9 * jb, "the preview must matter here: {ja} vs {jb}");
}

#[test]
fn a_bad_preview_is_an_error_and_changes_nothing() {
    let mut c = CartPoleMpc::new();
    let x0 = [0.1, 0.0, 0.0, 0.0];
    let mut refs = [[0.0; NX]; N];
    refs[3][2] = f64::NAN;
    assert_eq!(
        c.step_with_preview(&x0, &refs).unwrap_err(),
        MpcError::ReferenceOutOfRange(3 * NX + 2)
    );
    refs[3][2] = 1e300;
    assert_eq!(
        c.step_with_preview(&x0, &refs).unwrap_err(),
        MpcError::ReferenceOutOfRange(3 * NX + 2)
    );
    // Nothing changed: the next step is a cold start's.
    let mut fresh = CartPoleMpc::new();
    assert_eq!(c.step(&x0).unwrap(), fresh.step(&x0).unwrap());
}

/// Closed-loop sine tracking of the cart position: max |p − p_ref| with the preview below the
/// constant-reference loop (reference set each step), and |φ| ≤ 0.1 throughout.
#[test]
fn preview_tracks_a_sine_better_than_a_reference_set_each_step() {
    let (with, without, viol) = track(0.25, 500);
    println!(
        "0.25 Hz: max error with preview {with:.4}, constant reference {without:.4}, violation {viol:.2e}"
    );
    assert!(with < 0.5 * without, "{with} vs {without}");
    assert!(viol <= 1e-7, "{viol}");
}

/// (max error with preview, without, max violation of |φ| ≤ 0.1) over `steps` steps.
fn track(hz: f64, steps: usize) -> (f64, f64, f64) {
    let ts = 0.02;
    let w = 2.0 * core::f64::consts::PI * hz;
    let r = |k: usize| {
        let t = k as f64 * ts;
        [0.2 * (w * t).sin(), 0.2 * w * (w * t).cos(), 0.0, 0.0]
    };
    let (mut x, mut y) = ([0.0; NX], [0.0; NX]);
    let (mut a, mut b) = (CartPoleMpc::new(), CartPoleMpc::new());
    let (mut ea, mut eb, mut viol) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..steps {
        let refs: [[f64; NX]; N] = core::array::from_fn(|j| r(k + j + 1));
        let sa = a.step_with_preview(&x, &refs).unwrap();
        assert!(sa.status.is_feasible());
        b.set_reference(&r(k), &[0.0]).unwrap();
        let sb = b.step(&y).unwrap();
        x = next(&x, sa.u[0]);
        y = next(&y, sb.u[0]);
        if k > 50 {
            ea = ea.max((x[0] - r(k + 1)[0]).abs());
            eb = eb.max((y[0] - r(k + 1)[0]).abs());
        }
        viol = viol.max(x[2].abs() - 0.1).max(y[2].abs() - 0.1);
    }
    (ea, eb, viol.max(0.0))
}

/// x2 grows by 10 % per step and B does not reach it: accepted only with
/// `allow_unstable_modes = true`, and then every step says `Solved` while x2 diverges — why
/// the model is refused by default (tests/ui/mpc_unreachable_unstable_mode.rs).
#[mpc::linear_mpc(
    a = [[0.9, 0.0], [0.0, 1.1]], b = [[1.0], [0.0]],
    q = diag(1.0, 1.0), r = [[1.0]], horizon = 10, terminal = none,
    u_min = [-1.0], u_max = [1.0],
    allow_unstable_modes = true,
)]
pub struct Unreachable;

#[test]
fn an_allowed_unreachable_mode_diverges_while_every_step_is_solved() {
    let mut c = UnreachableMpc::new();
    let mut x = [0.0, 0.1];
    for _ in 0..60 {
        let s = c.step(&x).unwrap();
        assert_eq!(s.status, MpcStatus::Solved);
        x = [0.9 * x[0] + s.u[0], 1.1 * x[1]];
    }
    assert!(x[1] > 20.0, "{x:?}");
}
