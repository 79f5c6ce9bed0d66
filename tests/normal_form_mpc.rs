//! `#[normal_form_mpc]`: the MPC on the exactly linear normal form (2.171) of a
//! `#[control_affine]` model, with the physical input limits mapped onto the virtual input.

use mpc::controller::MpcStatus;
use mpc::controller::normal_form::LaterStages;
use mpc::{SMatrix, SVector};

/// The pendulum (2.150) with |u| ≤ 8 N·m, below mgl = 9.81. The law's outer loop has the gentle
/// poles (−1, −1.5): unconstrained it swings up smoothly, but clipped to |u| ≤ 8 it cannot hold
/// the gravity compensation near horizontal and falls back (see `clipped_law_fails_where_ours_reaches`).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    poles = [-1.0, -1.5],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 20,
    q = [10.0, 1.0], r = [0.01],
    u_min = [-8.0], u_max = [8.0],
    y_ref = [3.141592653589793],
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

const P: Pendulum = Pendulum {
    m: 1.0,
    l: 1.0,
    g: 9.81,
};

fn rk4(p: &Pendulum, x: &SVector<f64, 2>, u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 2> {
    let k1 = p.dynamics(x, u);
    let k2 = p.dynamics(&(x + k1 * (dt / 2.0)), u);
    let k3 = p.dynamics(&(x + k2 * (dt / 2.0)), u);
    let k4 = p.dynamics(&(x + k3 * dt), u);
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

#[test]
fn prediction_equals_the_nonlinear_plant_under_held_v() {
    // Hold v over each sample by the law (at 1 ms, re-evaluating u = A⁻¹(v − b) — the exact
    // held v), and compare z(k) = Φ(x(k)) with z(k+1) = A z(k) + B v(k).
    let a = Pendulum::NF_A;
    let b = Pendulum::NF_B;
    let mut x = SVector::<f64, 2>::new(0.3, -0.2);
    let mut z = P.normal_form(&x);
    let mut worst: f64 = 0.0;
    for k in 0..40 {
        let v = SVector::<f64, 1>::new((k as f64 * 0.3).sin() * 3.0);
        // RK4 on ẋ = f(x) + g(x)·A(x)⁻¹(v − b(x)): the law evaluated at every stage, v held.
        let rhs = |x: &SVector<f64, 2>| P.dynamics(x, &P.linearizing_control(x, &v).unwrap());
        for _ in 0..50 {
            let k1 = rhs(&x);
            let k2 = rhs(&(x + k1 * 5e-4));
            let k3 = rhs(&(x + k2 * 5e-4));
            let k4 = rhs(&(x + k3 * 1e-3));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (1e-3 / 6.0);
        }
        z = SVector::<f64, 2>::new(
            a[0] * z[0] + a[1] * z[1] + b[0] * v[0],
            a[2] * z[0] + a[3] * z[1] + b[1] * v[0],
        );
        let zx = P.normal_form(&x);
        worst = worst.max((zx - z).abs().max());
    }
    assert!(worst < 1e-9, "prediction error {worst}");
}

fn swing(later: LaterStages) -> (f64, f64) {
    let mut c = PendulumNfMpc::<f64>::new();
    c.set_later_stages(later);
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let mut peak: f64 = 0.0;
    for _ in 0..200 {
        let s = c.step(&P, &x).unwrap();
        assert_eq!(s.status, MpcStatus::Solved);
        peak = peak.max(s.u[0].abs());
        let u = SVector::<f64, 1>::new(s.u[0]);
        for _ in 0..10 {
            x = rk4(&P, &x, &u, 0.005);
        }
    }
    ((x[0] - core::f64::consts::PI).abs() + x[1].abs(), peak)
}

#[test]
fn swing_up_reaches_upright_within_the_limits() {
    for later in [LaterStages::Frozen, LaterStages::Predicted] {
        let (err, peak) = swing(later);
        assert!(peak <= 8.0, "{later:?}: |u| = {peak}");
        assert!(peak >= 8.0 - 1e-9, "{later:?}: the limit must be reached");
        assert!(err < 1e-3, "{later:?}: final error {err}");
    }
}

#[test]
fn reference_with_derivatives_and_faults() {
    let mut c = PendulumNfMpc::<f64>::new();
    let bad = SMatrix::<f64, 1, 3>::new(f64::NAN, 0.0, 0.0);
    assert!(c.set_reference(&bad).is_err());
    let x = SVector::<f64, 2>::new(f64::NAN, 0.0);
    assert!(c.step(&P, &x).is_err());
    let nanp = Pendulum {
        m: f64::NAN,
        l: 1.0,
        g: 9.81,
    };
    assert!(c.step(&nanp, &SVector::<f64, 2>::new(0.1, 0.0)).is_err());
}

/// The FL law (2.152) clipped to |u| ≤ 8, the same swing-up: (final error, largest θ, unconstrained peak).
fn clipped_swing() -> (f64, f64, f64) {
    let pi = core::f64::consts::PI;
    let y_ref = Pendulum::constant_reference(&SVector::<f64, 1>::new(pi));
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let (mut top, mut peak) = (0.0_f64, 0.0_f64);
    for _ in 0..200 {
        let u = P.control(&x, &y_ref).unwrap()[0];
        peak = peak.max(u.abs());
        let u = SVector::<f64, 1>::new(u.clamp(-8.0, 8.0));
        for _ in 0..10 {
            x = rk4(&P, &x, &u, 0.005);
        }
        top = top.max(x[0]);
    }
    ((x[0] - pi).abs() + x[1].abs(), top, peak)
}

#[test]
fn clipped_law_fails_where_ours_reaches() {
    // Same plant, start, limit and 10 s: the clipped law loses the swing (it never gets past
    // ~1.7 rad and ends hanging near its start), the normal-form MPC reaches upright.
    let (err, top, peak) = clipped_swing();
    assert!(
        peak > 8.0,
        "the clipped law must actually be clipped (peak {peak})"
    );
    assert!(
        top < 2.0,
        "the clipped law was expected to lose the swing (top {top})"
    );
    assert!(
        err > 1.0,
        "the clipped law was expected to miss upright (error {err})"
    );
    for later in [LaterStages::Frozen, LaterStages::Predicted] {
        let (ours, _) = swing(later);
        assert!(ours < 1e-3, "{later:?}: final error {ours}");
    }
}

/// A tiny deterministic generator (no extra dependency).
fn next(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
}

#[test]
fn applied_input_never_leaves_its_bounds_monte_carlo() {
    let mut seed = 7u64;
    let mut saturated = 0;
    for start in 0..1000 {
        let later = if start % 2 == 0 {
            LaterStages::Frozen
        } else {
            LaterStages::Predicted
        };
        let mut c = PendulumNfMpc::<f64>::new();
        c.set_later_stages(later);
        let mut x = SVector::<f64, 2>::new(
            (next(&mut seed) - 0.5) * 4.0 * core::f64::consts::PI,
            (next(&mut seed) - 0.5) * 20.0,
        );
        for _ in 0..5 {
            let s = c.step(&P, &x).unwrap();
            assert!(s.u[0].abs() <= 8.0, "start {start}: u = {}", s.u[0]);
            if s.u[0].abs() >= 8.0 - 1e-9 {
                saturated += 1;
            }
            let u = SVector::<f64, 1>::new(s.u[0]);
            x = rk4(&P, &x, &u, 0.05);
        }
    }
    assert!(
        saturated > 500,
        "the Monte Carlo must exercise the limits ({saturated})"
    );
}

/// The pendulum with the output bound θ ≤ 2.8 (where |u| ≤ 8 can hold it), hard.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 20, q = [10.0, 1.0], r = [0.01],
    u_min = [-8.0], u_max = [8.0], y_max = [2.8], y_ref = [3.141592653589793],
)]
pub struct BoundedHard;

/// The same bound, soft (exact penalty ρ = 1e4, slack weight 1).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 20, q = [10.0, 1.0], r = [0.01],
    u_min = [-8.0], u_max = [8.0], y_max = [2.8], y_ref = [3.141592653589793],
    soft_penalty = 1e4,
)]
pub struct BoundedSoft;

#[test]
fn soft_output_bounds_equal_hard_when_feasible_and_solve_when_not() {
    assert_eq!(BoundedSoft::NF_SLACKS, 1);
    assert_eq!(BoundedHard::NF_SLACKS, 0);
    // Feasible from hanging: the exact penalty gives the hard problem's solution, step by step.
    let (mut hard, mut soft) = (
        BoundedHardNfMpc::<f64>::new(),
        BoundedSoftNfMpc::<f64>::new(),
    );
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let mut top: f64 = 0.0;
    for _ in 0..100 {
        let (h, s) = (
            hard.step(&BoundedHard, &x).unwrap(),
            soft.step(&BoundedSoft, &x).unwrap(),
        );
        assert_eq!(h.status, MpcStatus::Solved);
        assert_eq!(s.status, MpcStatus::Solved);
        assert!(
            (h.u[0] - s.u[0]).abs() < 1e-6,
            "hard {} vs soft {}",
            h.u[0],
            s.u[0]
        );
        x = rk4_unit(&x, h.u[0], |x, u| BoundedHard.dynamics(x, u));
        top = top.max(x[0]);
    }
    assert!(
        top > 2.7 && top < 2.8 + 1e-3,
        "the bound must be reached and held (top {top})"
    );
    // Started above the bound moving up, the hard problem is infeasible, the soft one is solved
    // and brings θ back below the bound within the limits.
    let x0 = SVector::<f64, 2>::new(3.0, 1.0);
    let h = BoundedHardNfMpc::<f64>::new()
        .step(&BoundedHard, &x0)
        .unwrap();
    assert_eq!(h.status, MpcStatus::Infeasible);
    assert!(h.u[0].abs() <= 8.0);
    let mut soft = BoundedSoftNfMpc::<f64>::new();
    let mut x = x0;
    for _ in 0..60 {
        let s = soft.step(&BoundedSoft, &x).unwrap();
        assert_eq!(s.status, MpcStatus::Solved);
        assert!(s.u[0].abs() <= 8.0);
        x = rk4_unit(&x, s.u[0], |x, u| BoundedSoft.dynamics(x, u));
    }
    assert!(
        x[0] < 2.8 + 1e-3,
        "θ = {} must be back below the bound",
        x[0]
    );
}

/// One sample of 0.05 s (10 RK4 substeps) of a unit-parameter pendulum.
fn rk4_unit(
    x: &SVector<f64, 2>,
    u: f64,
    f: impl Fn(&SVector<f64, 2>, &SVector<f64, 1>) -> SVector<f64, 2>,
) -> SVector<f64, 2> {
    let u = SVector::<f64, 1>::new(u);
    let h = 0.005;
    let mut x = *x;
    for _ in 0..10 {
        let k1 = f(&x, &u);
        let k2 = f(&(x + k1 * (h / 2.0)), &u);
        let k3 = f(&(x + k2 * (h / 2.0)), &u);
        let k4 = f(&(x + k3 * h), &u);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[test]
fn f32_controller_swings_up_within_the_limits() {
    // The same tables in f32: the plant runs in f64, the controller sees the state rounded to f32.
    let mut c = PendulumNfMpc::<f32>::new();
    c.set_later_stages(LaterStages::Predicted);
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let mut peak: f32 = 0.0;
    for _ in 0..200 {
        let xf = SVector::<f32, 2>::new(x[0] as f32, x[1] as f32);
        let s = c.step(&P, &xf).unwrap();
        assert!(s.u[0].abs() <= 8.0, "u = {}", s.u[0]);
        peak = peak.max(s.u[0].abs());
        let u = SVector::<f64, 1>::new(s.u[0] as f64);
        for _ in 0..10 {
            x = rk4(&P, &x, &u, 0.005);
        }
    }
    assert!(peak >= 8.0 - 1e-4, "the limit must be reached ({peak})");
    let err = (x[0] - core::f64::consts::PI).abs() + x[1].abs();
    assert!(err < 1e-3, "final error {err}");
}

#[test]
fn unconstrained_optimum_is_accepted_when_every_row_holds() {
    // Near upright the limits are slack: the step is the unconstrained optimum
    // v0 = v_r + K_e[0,:]·(z(0) − z_r), no QP iteration, and u = A⁻¹(v0 − b).
    let mut c = PendulumNfMpc::<f64>::new();
    let x = SVector::<f64, 2>::new(core::f64::consts::PI - 0.05, 0.1);
    let s = c.step(&P, &x).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
    assert_eq!(s.iterations, 0);
    let z = P.normal_form(&x);
    let k = Pendulum::NF_K_E;
    let v0 = k[0] * (z[0] - core::f64::consts::PI) + k[1] * z[1];
    assert!((s.v[0] - v0).abs() < 1e-12, "{} vs {v0}", s.v[0]);
    let u = (v0 - P.lie_f_r(&x)[0]) / P.decoupling_matrix(&x)[(0, 0)];
    assert!((s.u[0] - u).abs() < 1e-12);
    // Far from it the limits bind: the QP iterates and the input sits on its limit.
    let s = c.step(&P, &SVector::<f64, 2>::new(0.0, 0.0)).unwrap();
    assert!(s.iterations > 0 && (s.u[0] - 8.0).abs() < 1e-9, "{s:?}");
}

/// Two inputs with a state-dependent decoupling matrix, so the rows of the input limits change
/// at every step (the warm start rebuilds its factor from the kept ids), and a bound on the
/// first output.
#[mpc::control_affine(
    state = [q1, q2, w1, w2], input = [t1, t2],
    f = [w1, w2, -2.0 * q1.sin() + 0.3 * w1 * w2, -q2.sin() - 0.2 * w1 * w1],
    g = [[0.0, 0.0], [0.0, 0.0], [1.0 + 0.3 * q2.cos(), 0.4 * q2.cos()], [0.2 * q1.sin(), 1.0]],
    output = [q1, q2],
    poles = [-2.0, -3.0],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 12,
    q = [10.0, 1.0, 10.0, 1.0], r = [0.01, 0.01],
    u_min = [-3.0, -1.5], u_max = [3.0, 1.5],
    y_max = [1.1, 10.0], y_ref = [1.0, -0.5],
)]
pub struct TwoInput;

/// One input, Φ not affine in x (z₂ = (1 + 0.6 x₁²) x₂: x from z by Newton) and A(x) depending
/// on x₁ (the rows change at every step).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1 + 0.2 * x1.powi(3)],
    poles = [-2.0, -3.0],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 15, q = [10.0, 1.0], r = [0.01],
    u_min = [-2.0], u_max = [2.0], y_ref = [1.5],
)]
pub struct CurvedOutput;

/// u = A(x)⁻¹(v − b(x)) unclamped, for two inputs.
fn unclamped_two(x: &SVector<f64, 4>, v: &[f64]) -> [f64; 2] {
    let a = TwoInput.decoupling_matrix(x);
    let b = TwoInput.lie_f_r(x);
    let u = a.try_inverse().unwrap() * SVector::<f64, 2>::new(v[0] - b[0], v[1] - b[1]);
    [u[0], u[1]]
}

#[test]
fn warm_started_steps_respect_every_row_and_equal_cold_solves() {
    // Along closed loops from random starts: the applied u always within its bounds; every
    // Solved answer meets every row (the input rows of all stages with A, b frozen at x(0),
    // the output rows on the predicted z) and, with frozen later stages, equals the answer of a
    // fresh (cold) controller at the same state: the warm start changes the path, not the
    // answer.
    // Φ is affine here (z = (q1, w1, q2, w2)): x from z by the compile-time inverse.
    assert_eq!(
        TwoInput::NF_PHI_JACOBIAN_INVERSE,
        [
            1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0
        ]
    );
    let (lo, hi) = ([-3.0, -1.5], [3.0, 1.5]);
    let mut seed = 11u64;
    let (mut warm_constrained, mut compared) = (0, 0);
    for start in 0..120 {
        let later = if start % 3 == 2 {
            LaterStages::Predicted
        } else {
            LaterStages::Frozen
        };
        let mut c = TwoInputNfMpc::<f64>::new();
        c.set_later_stages(later);
        let mut x =
            SVector::<f64, 4>::from_fn(|i, _| (next(&mut seed) - 0.5) * [2.0, 2.0, 6.0, 6.0][i]);
        for _ in 0..25 {
            let s = c.step(&TwoInput, &x).unwrap();
            for j in 0..2 {
                assert!(
                    s.u[j] >= lo[j] && s.u[j] <= hi[j],
                    "start {start}: u = {:?}",
                    s.u
                );
            }
            if s.status == MpcStatus::Solved {
                let v = c.v_seq().to_vec();
                let stages = if later == LaterStages::Frozen { 12 } else { 1 };
                for k in 0..stages {
                    let u = unclamped_two(&x, &v[2 * k..2 * k + 2]);
                    for j in 0..2 {
                        let tol = 1e-6 * (1.0 + hi[j]);
                        assert!(
                            u[j] >= lo[j] - tol && u[j] <= hi[j] + tol,
                            "start {start} stage {k}: {u:?}"
                        );
                    }
                }
                for k in 0..12 {
                    assert!(
                        c.z_pred()[4 * k] <= 1.1 + 1e-6,
                        "start {start}: y = {}",
                        c.z_pred()[4 * k]
                    );
                }
                if s.iterations > 0 {
                    warm_constrained += 1;
                }
                if later == LaterStages::Frozen {
                    let mut cold = TwoInputNfMpc::<f64>::new();
                    let sc = cold.step(&TwoInput, &x).unwrap();
                    assert_eq!(sc.status, MpcStatus::Solved);
                    for (a, b) in v.iter().zip(cold.v_seq()) {
                        assert!(
                            (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                            "start {start}: {a} vs {b}"
                        );
                    }
                    compared += 1;
                }
            }
            x = rk4_two(&x, &s.u);
        }
    }
    assert!(
        warm_constrained > 200 && compared > 1000,
        "{warm_constrained} constrained, {compared} compared"
    );
}

fn rk4_two(x: &SVector<f64, 4>, u: &[f64; 2]) -> SVector<f64, 4> {
    let u = SVector::<f64, 2>::new(u[0], u[1]);
    let h = 0.005;
    let mut x = *x;
    for _ in 0..10 {
        let k1 = TwoInput.dynamics(&x, &u);
        let k2 = TwoInput.dynamics(&(x + k1 * (h / 2.0)), &u);
        let k3 = TwoInput.dynamics(&(x + k2 * (h / 2.0)), &u);
        let k4 = TwoInput.dynamics(&(x + k3 * h), &u);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[test]
fn newton_recovery_of_a_curved_normal_form() {
    // Φ is not affine (no compile-time inverse): the predicted later stages recover x by
    // Newton; the loop stays within the limits, its Solved stage-0 rows hold unclamped, and it
    // reaches the reference with both approximations.
    for later in [LaterStages::Frozen, LaterStages::Predicted] {
        let mut c = CurvedOutputNfMpc::<f64>::new();
        c.set_later_stages(later);
        let mut x = SVector::<f64, 2>::new(-0.5, 0.0);
        let mut constrained = 0;
        for _ in 0..150 {
            let s = c.step(&CurvedOutput, &x).unwrap();
            assert!(s.u[0].abs() <= 2.0, "u = {}", s.u[0]);
            if s.status == MpcStatus::Solved {
                let u = (s.v[0] - CurvedOutput.lie_f_r(&x)[0])
                    / CurvedOutput.decoupling_matrix(&x)[(0, 0)];
                assert!(u.abs() <= 2.0 + 1e-6, "unclamped u = {u}");
            }
            if s.iterations > 0 {
                constrained += 1;
            }
            x = rk4_unit(&x, s.u[0], |x, u| CurvedOutput.dynamics(x, u));
        }
        let y = CurvedOutput.normal_form(&x)[0];
        assert!(constrained > 0, "the limits must bind");
        assert!((y - 1.5).abs() < 1e-4, "{later:?}: y = {y}");
    }
}
