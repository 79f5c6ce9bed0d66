//! Features of `#[linear_mpc]` beyond the benchmarks, each in closed loop on a simulated plant:
//! run-time faults as values (non-finite state, infeasible hard bounds with a fallback, the
//! iteration limit), soft constraints, reference tracking, offset-free tracking under a
//! constant load, rate bounds, the terminal equality (2.117), prestabilisation, and `f32`.
// Matrix–vector products of the simulations read clearest with indices.
#![allow(clippy::excessive_precision, clippy::needless_range_loop)]

use mpc::controller::{MpcError, MpcStatus};

/// Double integrator with a hard velocity bound.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-1e30, -0.5], x_max = [1e30, 0.5],
)]
pub struct HardDi;

/// The same with the velocity bound softened (exact penalty).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-1e30, -0.5], x_max = [1e30, 0.5],
    soft_penalty = 1e3,
)]
pub struct SoftDi;

fn sim(a: &[f64], b: &[f64], x: &[f64; 2], u: &[f64]) -> [f64; 2] {
    let mut n = [0.0; 2];
    for i in 0..2 {
        n[i] = a[i * 2] * x[0] + a[i * 2 + 1] * x[1] + b[i] * u[0];
    }
    n
}

#[test]
fn a_non_finite_state_is_an_error_before_any_solve() {
    let mut c = HardDiMpc::new();
    assert_eq!(c.step(&[f64::NAN, 0.0]), Err(MpcError::NonFiniteState(0)));
    assert_eq!(
        c.step(&[0.0, f64::INFINITY]),
        Err(MpcError::NonFiniteState(1))
    );
    // The controller still works afterwards.
    assert_eq!(c.step(&[1.0, 0.0]).unwrap().status, MpcStatus::Solved);
}

#[test]
fn violated_hard_bound_is_infeasible_with_a_fallback_and_soft_is_solved_with_slack() {
    // v = 2 ≫ 0.5: no input in [−1, 1] brings v(1) = 2 + 0.1u back within 0.5.
    let x0 = [0.0, 2.0];
    let s = HardDiMpc::new().step(&x0).unwrap();
    assert_eq!(s.status, MpcStatus::Infeasible);
    assert!(
        s.u[0].is_finite() && s.u[0].abs() <= 1.0,
        "fallback {:?}",
        s.u
    );
    // The fallback brakes (the unconstrained optimum saturated).
    assert_eq!(s.u[0], -1.0);
    let s = SoftDiMpc::new().step(&x0).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
    assert!(s.max_slack > 1.0, "slack {}", s.max_slack);
    assert_eq!(s.u[0], -1.0);
    // Exact penalty: where the hard problem is feasible, the soft one gives the same answer.
    let x0 = [1.0, 0.3];
    let (mut hc, mut sc) = (HardDiMpc::new(), SoftDiMpc::new());
    let (h, sft) = (hc.step(&x0).unwrap(), sc.step(&x0).unwrap());
    assert_eq!(h.status, MpcStatus::Solved);
    let d = hc
        .u_seq()
        .iter()
        .zip(&sc.u_seq())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        d < 1e-8 && sft.max_slack < 1e-9,
        "diff {d:e} slack {}",
        sft.max_slack
    );
}

#[test]
fn soft_constraints_recover_in_closed_loop() {
    let mut c = SoftDiMpc::new();
    let mut x = [0.0, 2.0];
    for _ in 0..80 {
        let s = c.step(&x).unwrap();
        assert_eq!(s.status, MpcStatus::Solved);
        assert!(s.u[0].abs() <= 1.0 + 1e-12);
        x = sim(&SoftDi::A, &SoftDi::B, &x, &s.u);
    }
    assert!(x[1].abs() <= 0.5 + 1e-9 && x[0].abs() < 0.05, "{x:?}");
}

/// Needs many active-set changes from x0 = [10, 0]; limited to 2.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 30,
    u_min = [-1.0], u_max = [1.0], max_iterations = 2,
)]
pub struct LimitedDi;

#[test]
fn the_iteration_limit_is_a_status_never_solved() {
    let mut c = LimitedDiMpc::new();
    let s = c.step(&[10.0, 0.0]).unwrap();
    assert_eq!(s.status, MpcStatus::MaxIterations);
    assert!(c.u_seq().iter().all(|u| u.abs() <= 1.0));
    // With the default limit the same problem is solved.
    let mut c = LimitedDiMpc::new();
    c.settings_mut().max_iter = 1000;
    assert_eq!(c.step(&[10.0, 0.0]).unwrap().status, MpcStatus::Solved);
}

/// State reference tracking with run-time references.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_ref = [1.0, 0.0],
)]
pub struct TrackDi;

#[test]
fn tracks_state_references_set_at_run_time() {
    let mut c = TrackDiMpc::new();
    let mut x = [0.0, 0.0];
    for _ in 0..100 {
        let s = c.step(&x).unwrap();
        x = sim(&TrackDi::A, &TrackDi::B, &x, &s.u);
    }
    assert!((x[0] - 1.0).abs() < 1e-4 && x[1].abs() < 1e-4, "{x:?}");
    c.set_reference(&[-2.0, 0.0], &[0.0]).unwrap();
    for _ in 0..150 {
        let s = c.step(&x).unwrap();
        assert!(s.u[0].abs() <= 1.0 + 1e-12);
        x = sim(&TrackDi::A, &TrackDi::B, &x, &s.u);
    }
    assert!((x[0] + 2.0).abs() < 1e-4, "{x:?}");
    assert_eq!(
        c.set_reference(&[f64::NAN, 0.0], &[0.0]),
        Err(MpcError::NonFiniteReference(0))
    );
    assert_eq!(c.reference().0, &[-2.0, 0.0]);
}

/// A damped mass with position output: offset-free tracking of y = x1 under a constant load.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.01]], horizon = 20,
    u_min = [-5.0], u_max = [5.0], y_ref = [1.0], offset_free = true,
)]
pub struct OffsetFree;

/// The same without the disturbance model.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.01]], horizon = 20,
    u_min = [-5.0], u_max = [5.0], y_ref = [1.0],
)]
pub struct NotOffsetFree;

#[test]
fn offset_free_tracking_rejects_a_constant_load() {
    let load = -0.7; // an unmodelled constant input disturbance
    let run = |offset_free: bool| {
        let mut x = [0.0, 0.0];
        let (mut c1, mut c2) = (OffsetFreeMpc::new(), NotOffsetFreeMpc::new());
        for _ in 0..300 {
            let u = if offset_free {
                c1.step(&x).unwrap().u
            } else {
                c2.step(&x).unwrap().u
            };
            assert!(u[0].abs() <= 5.0 + 1e-12);
            x = sim(&OffsetFree::A, &OffsetFree::B, &x, &[u[0] + load]);
        }
        (x, c1.disturbance()[0])
    };
    let (x, d) = run(true);
    assert!((x[0] - 1.0).abs() < 1e-6, "offset-free: y = {}", x[0]);
    assert!((d - load).abs() < 1e-6, "estimated load {d}");
    let (x, _) = run(false);
    assert!(
        (x[0] - 1.0).abs() > 1e-2,
        "without the disturbance model an offset remains: {}",
        x[0]
    );
}

/// Input-rate bounds |u(k) − u(k−1)| ≤ 0.1.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.1], du_max = [0.1],
)]
pub struct RateDi;

#[test]
fn rate_bounds_hold_in_closed_loop() {
    let mut c = RateDiMpc::new();
    let mut x = [2.0, 0.0];
    let mut prev: Option<f64> = None;
    for _ in 0..200 {
        let s = c.step(&x).unwrap();
        assert_eq!(s.status, MpcStatus::Solved);
        if let Some(p) = prev {
            assert!((s.u[0] - p).abs() <= 0.1 + 1e-9, "{} after {p}", s.u[0]);
        }
        let u_seq = c.u_seq();
        for k in 1..20 {
            assert!((u_seq[k] - u_seq[k - 1]).abs() <= 0.1 + 1e-9);
        }
        prev = Some(s.u[0]);
        x = sim(&RateDi::A, &RateDi::B, &x, &s.u);
    }
    assert!(x[0].abs() < 1e-2, "{x:?}");
}

/// Terminal equality x(N) = 0 (2.117).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 30,
    u_min = [-1.0], u_max = [1.0], terminal = equality,
)]
pub struct EqDi;

#[test]
fn terminal_equality_reaches_the_origin_in_the_prediction() {
    let x0 = [0.5, -0.2];
    let mut c = EqDiMpc::new();
    let s = c.step(&x0).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
    let u_seq = c.u_seq();
    let mut x = x0;
    for k in 0..30 {
        assert!(u_seq[k].abs() <= 1.0 + 1e-9);
        x = sim(&EqDi::A, &EqDi::B, &x, &[u_seq[k]]);
    }
    assert!(x[0].abs() < 1e-9 && x[1].abs() < 1e-9, "x(N) = {x:?}");
}

/// AFTI-16 (unstable) with prestabilisation u = −Kx + v, against the plain formulation: the
/// same optimum, a better-conditioned H.
#[mpc::linear_mpc(
    a_c = [[-0.0151, -60.5651, 0.0, -32.174], [-0.0001, -1.3411, 0.9929, 0.0], [0.00018, 43.2541, -0.86939, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b_c = [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0.0, 0.0]],
    sample_time = 0.05,
    q = diag(1e-6, 10.000001, 1e-6, 10.000001), r = diag(0.01, 0.01), p = diag(1e-6, 10.000001, 1e-6, 10.000001),
    horizon = 10, u_min = [-25.0, -25.0], u_max = [25.0, 25.0],
    x_min = [-1e30, -0.5, -1e30, -1e30], x_max = [1e30, 0.5, 1e30, 1e30], x_ref = [0.0, 0.0, 0.0, 10.0],
    prestabilize = true,
)]
pub struct AftiPre;

#[mpc::linear_mpc(
    a_c = [[-0.0151, -60.5651, 0.0, -32.174], [-0.0001, -1.3411, 0.9929, 0.0], [0.00018, 43.2541, -0.86939, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b_c = [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0.0, 0.0]],
    sample_time = 0.05,
    q = diag(1e-6, 10.000001, 1e-6, 10.000001), r = diag(0.01, 0.01), p = diag(1e-6, 10.000001, 1e-6, 10.000001),
    horizon = 10, u_min = [-25.0, -25.0], u_max = [25.0, 25.0],
    x_min = [-1e30, -0.5, -1e30, -1e30], x_max = [1e30, 0.5, 1e30, 1e30], x_ref = [0.0, 0.0, 0.0, 10.0],
)]
pub struct AftiPlain;

/// AFTI-16 at N = 50, which the plain formulation refuses (cond(H) too large): prestabilised.
#[mpc::linear_mpc(
    a_c = [[-0.0151, -60.5651, 0.0, -32.174], [-0.0001, -1.3411, 0.9929, 0.0], [0.00018, 43.2541, -0.86939, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b_c = [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0.0, 0.0]],
    sample_time = 0.05,
    q = diag(1e-6, 10.000001, 1e-6, 10.000001), r = diag(0.01, 0.01),
    horizon = 50, u_min = [-25.0, -25.0], u_max = [25.0, 25.0],
    x_min = [-1e30, -0.5, -1e30, -1e30], x_max = [1e30, 0.5, 1e30, 1e30], x_ref = [0.0, 0.0, 0.0, 10.0],
    prestabilize = true,
)]
pub struct Afti50;

#[test]
fn prestabilisation_gives_the_same_optimum_with_better_conditioning() {
    let mut pre = AftiPreMpc::new();
    let mut plain = AftiPlainMpc::new();
    let mut x = [0.0; 4];
    for _ in 0..15 {
        let (a, b) = (pre.step(&x).unwrap(), plain.step(&x).unwrap());
        assert_eq!((a.status, b.status), (MpcStatus::Solved, MpcStatus::Solved));
        let d = pre
            .u_seq()
            .iter()
            .zip(&plain.u_seq())
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-6, "prestabilised and plain U differ by {d:e}");
        let mut next = [0.0; 4];
        for i in 0..4 {
            for j in 0..4 {
                next[i] += AftiPlain::A[i * 4 + j] * x[j];
            }
            for j in 0..2 {
                next[i] += AftiPlain::B[i * 2 + j] * a.u[j];
            }
        }
        x = next;
    }
    const _: () = assert!(AftiPre::COND_H < AftiPlain::COND_H);
    const _: () = assert!(Afti50::COND_H < 1e10);
}

#[test]
fn afti16_at_horizon_50_runs_prestabilised() {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| {
            let mut c = Afti50Mpc::new();
            let mut x = [0.0; 4];
            for _ in 0..60 {
                let s = c.step(&x).unwrap();
                assert_eq!(s.status, MpcStatus::Solved);
                assert!(s.u.iter().all(|u| u.abs() <= 25.0 + 1e-9), "{:?}", s.u);
                let mut next = [0.0; 4];
                for i in 0..4 {
                    for j in 0..4 {
                        next[i] += Afti50::A[i * 4 + j] * x[j];
                    }
                    for j in 0..2 {
                        next[i] += Afti50::B[i * 2 + j] * s.u[j];
                    }
                }
                x = next;
                assert!(x[1].abs() <= 0.5 + 1e-6, "attack angle bound: {x:?}");
            }
            assert!((x[3] - 10.0).abs() < 0.5, "pitch approaches 10: {x:?}");
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn f32_controller_from_the_same_tables() {
    let mut c = TrackDiMpc::<f32>::default();
    let mut x = [0.0f32, 0.0];
    for _ in 0..100 {
        let s = c.step(&x).unwrap();
        assert!(s.u[0].abs() <= 1.0);
        let (a, b) = (TrackDi::A, TrackDi::B);
        x = [
            (a[0] * x[0] as f64 + a[1] * x[1] as f64 + b[0] * s.u[0] as f64) as f32,
            (a[2] * x[0] as f64 + a[3] * x[1] as f64 + b[1] * s.u[0] as f64) as f32,
        ];
    }
    assert!((x[0] - 1.0).abs() < 1e-3, "{x:?}");
}

/// Output bounds on y = Cx (a position limit) through C, softened.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 30,
    u_min = [-1.0], u_max = [1.0], y_min = [-0.2], y_max = [1e30],
    x_ref = [-1.0, 0.0], soft_penalty = 1e4,
)]
pub struct OutputBounded;

#[test]
fn output_bounds_keep_the_output_above_its_limit() {
    // The reference −1 lies beyond the output bound y ≥ −0.2: the output settles on the bound.
    let mut c = OutputBoundedMpc::new();
    let mut x = [0.5, 0.0];
    for _ in 0..200 {
        let s = c.step(&x).unwrap();
        assert_eq!(s.status, MpcStatus::Solved);
        x = sim(&OutputBounded::A, &OutputBounded::B, &x, &s.u);
        assert!(x[0] >= -0.2 - 1e-6, "y = {}", x[0]);
    }
    assert!((x[0] + 0.2).abs() < 1e-4, "{x:?}");
}
