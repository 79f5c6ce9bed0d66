//! Bounds changed at run time (issue 15.3): `set_input_bounds`, `set_state_bounds`,
//! `set_output_bounds`, `set_rate_bounds` change only the QP's right-hand sides.
//!
//! - A controller whose bounds are changed steps exactly as one *compiled* with the new bounds
//!   (the same optimum to 1e-9), on the fixed path, the general path, with rate, output and
//!   soft bounds, prestabilisation, and a linearised model (absolute bounds).
//! - A bound lifted with ±∞ behaves as one never declared.
//! - Bad values (NaN, wrong side, lower above upper, a bound the declaration lacks) are errors
//!   that change nothing.
//! - Fuzz: random bound changes along warm-started closed loops; every `Solved` step meets the
//!   bounds in force, with the predicted states recomputed here from A and B.
//!
//! `cargo test --test mpc_runtime_bounds -- --nocapture`

#![allow(clippy::needless_range_loop)]

#[path = "support/plants.rs"]
mod plants;
use plants::{Rng, di, osc, pendulum};

use mpc::controller::{MpcError, MpcStatus};

const INF: f64 = f64::INFINITY;

// Fixed path: input and state bounds, a state reference.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-3.0, -0.5], x_max = [3.0, 0.5],
    x_ref = [0.0, 0.0],
)]
pub struct Wide;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-0.6], u_max = [0.8], x_min = [-2.5, -0.3], x_max = [3.0, 0.35],
    x_ref = [0.0, 0.0],
)]
pub struct Narrow;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_ref = [0.0, 0.0],
)]
pub struct InputOnly;

// General path: rate bounds.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 8,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.2], du_max = [0.2],
)]
pub struct RateWide;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 8,
    u_min = [-0.5], u_max = [0.8], du_min = [-0.1], du_max = [0.15],
)]
pub struct RateNarrow;

// Output bounds, seed indexing.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.1, 0.98]], b = [[0.0], [0.1]], c = [[1.0, 0.5]],
    q = diag(1.0, 0.1), r = [[0.05]], horizon = 12, terminal = none,
    u_min = [-2.0], u_max = [2.0], y_min = [-1.0], y_max = [1.2], x_ref = [0.5, 0.0],
)]
pub struct OutWide;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.1, 0.98]], b = [[0.0], [0.1]], c = [[1.0, 0.5]],
    q = diag(1.0, 0.1), r = [[0.05]], horizon = 12, terminal = none,
    u_min = [-2.0], u_max = [2.0], y_min = [-0.4], y_max = [0.7], x_ref = [0.5, 0.0],
)]
pub struct OutNarrow;

// Soft state bounds with rate bounds.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 15,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.3], du_max = [0.3],
    x_min = [-1e30, -0.4], x_max = [1e30, 0.4], soft_penalty = 1e3,
)]
pub struct SoftWide;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 15,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.3], du_max = [0.3],
    x_min = [-1e30, -0.25], x_max = [1e30, 0.3], soft_penalty = 1e3,
)]
pub struct SoftNarrow;

// Prestabilised: the input bounds are rows, not simple bounds.
#[mpc::linear_mpc(
    a = [[1.1, 0.1], [0.0, 1.05]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 25, prestabilize = true,
    u_min = [-1.0], u_max = [1.0], x_min = [-5.0, -1.0], x_max = [5.0, 1.0],
)]
pub struct PreWide;

#[mpc::linear_mpc(
    a = [[1.1, 0.1], [0.0, 1.05]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 25, prestabilize = true,
    u_min = [-0.7], u_max = [0.5], x_min = [-5.0, -0.6], x_max = [5.0, 1.0],
)]
pub struct PreNarrow;

// A linearised model: the API's bounds are absolute (u* = 9.81 sin 1 holds x* = (1, 0)).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
    operating_point = [1.0, 0.0], operating_input = [8.254830360965467],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30,
    u_min = [-20.0], u_max = [20.0], x_min = [0.0, -3.0], x_max = [2.0, 3.0])]
pub struct Held;

#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
    operating_point = [1.0, 0.0], operating_input = [8.254830360965467],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30,
    u_min = [2.0], u_max = [12.0], x_min = [0.0, -0.8], x_max = [2.0, 3.0])]
pub struct HeldNarrow;

fn unstable(x: [f64; 2], u: f64) -> [f64; 2] {
    [1.1 * x[0] + 0.1 * x[1] + 0.005 * u, 1.05 * x[1] + 0.1 * u]
}

/// Runs `changed` (bounds set at step `at`, by `set`) and `compiled` (declared with those
/// bounds) on the same states — the plant driven by `compiled` — and compares their steps
/// from `at` on: status and whole input sequence to 1e-9. With `reset`, both forget their
/// history at `at` (rate bounds depend on the input each applied last). Returns the largest
/// difference and how many compared steps had an active bound (the QP needed iterations).
macro_rules! lockstep {
    ($changed:ty, $compiled:ty, $x0:expr, $plant:expr, $at:expr, $reset:expr, $set:expr) => {{
        let mut a = <$changed>::new();
        let mut b = <$compiled>::new();
        let mut x: [f64; 2] = $x0;
        let (mut worst, mut active) = (0.0f64, 0usize);
        for k in 0..120 {
            if k == $at {
                ($set)(&mut a).expect("valid bounds");
                if $reset {
                    a.reset();
                    b.reset();
                }
            }
            let sa = a.step(&x).unwrap();
            let sb = b.step(&x).unwrap();
            if k >= $at {
                assert_eq!(sa.status, sb.status, "step {k}");
                let (ua, ub) = (a.u_seq(), b.u_seq());
                for (p, q) in ua.iter().zip(&ub) {
                    let d = (p - q).abs();
                    worst = worst.max(d);
                    assert!(d <= 1e-9 * (1.0 + q.abs()), "step {k}: {ua:?} vs {ub:?}");
                }
                // A step whose QP needed iterations: some bound was active.
                active += (sb.iterations > 0) as usize;
            }
            x = ($plant)(x, sb.u[0]);
        }
        (worst, active)
    }};
}

#[test]
fn changed_bounds_equal_compiled_bounds_on_the_fixed_path() {
    let set = |c: &mut WideMpc| {
        c.set_input_bounds(&[-0.6], &[0.8])?;
        c.set_state_bounds(&[-2.5, -0.3], &[3.0, 0.35])
    };
    let (worst, active) = lockstep!(WideMpc, NarrowMpc, [2.8, 0.0], di, 10, false, set);
    println!("fixed path: max |ΔU| = {worst:.1e}, {active} constrained steps");
    assert!(active > 5, "the new bounds were never active ({active})");
    let mut c = WideMpc::new();
    set(&mut c).unwrap();
    assert_eq!(c.input_bounds(), ([-0.6], [0.8]));
    assert_eq!(c.state_bounds(), ([-2.5, -0.3], [3.0, 0.35]));
}

#[test]
fn a_lifted_bound_is_one_never_declared() {
    let set = |c: &mut WideMpc| c.set_state_bounds(&[-INF, -INF], &[INF, INF]);
    let (worst, _) = lockstep!(WideMpc, InputOnlyMpc, [2.8, 0.4], di, 15, false, set);
    println!("state bounds lifted: max |ΔU| = {worst:.1e}");
    let mut c = WideMpc::new();
    set(&mut c).unwrap();
    assert_eq!(c.state_bounds(), ([-INF; 2], [INF; 2]));
    // And restored.
    c.set_state_bounds(&[-3.0, -0.5], &[3.0, 0.5]).unwrap();
    let mut w = WideMpc::new();
    let mut x = [2.8, 0.4];
    for _ in 0..60 {
        let (s1, s2) = (c.step(&x).unwrap(), w.step(&x).unwrap());
        assert!((s1.u[0] - s2.u[0]).abs() < 1e-9);
        x = di(x, s2.u[0]);
    }
}

#[test]
fn changed_rate_bounds_equal_compiled_ones() {
    let set = |c: &mut RateWideMpc| {
        c.set_input_bounds(&[-0.5], &[0.8])?;
        c.set_rate_bounds(&[-0.1], &[0.15])
    };
    let (worst, active) = lockstep!(RateWideMpc, RateNarrowMpc, [-4.0, -3.0], di, 8, true, set);
    println!("rate bounds: max |ΔU| = {worst:.1e}, {active} constrained steps");
    assert!(active > 3);
    let c = {
        let mut c = RateWideMpc::new();
        set(&mut c).unwrap();
        c
    };
    assert_eq!(c.rate_bounds(), ([-0.1], [0.15]));
}

#[test]
fn changed_output_soft_and_prestabilised_bounds_equal_compiled_ones() {
    let set = |c: &mut OutWideMpc| c.set_output_bounds(&[-0.4], &[0.7]);
    let (w1, _) = lockstep!(OutWideMpc, OutNarrowMpc, [-1.0, 0.0], osc, 5, false, set);
    let set = |c: &mut SoftWideMpc| c.set_state_bounds(&[-INF, -0.25], &[INF, 0.3]);
    let (w2, _) = lockstep!(SoftWideMpc, SoftNarrowMpc, [3.0, 0.0], di, 6, true, set);
    let set = |c: &mut PreWideMpc| {
        c.set_input_bounds(&[-0.7], &[0.5])?;
        c.set_state_bounds(&[-5.0, -0.6], &[5.0, 1.0])
    };
    let (w3, a3) = lockstep!(
        PreWideMpc,
        PreNarrowMpc,
        [1.5, 0.5],
        unstable,
        4,
        false,
        set
    );
    println!("output {w1:.1e}, soft {w2:.1e}, prestabilised {w3:.1e} ({a3} active)");
    assert!(a3 > 0);
}

#[test]
fn linearised_model_bounds_are_absolute() {
    let set = |c: &mut HeldMpc| {
        c.set_input_bounds(&[2.0], &[12.0])?;
        c.set_state_bounds(&[0.0, -0.8], &[2.0, 3.0])
    };
    let (worst, active) = lockstep!(HeldMpc, HeldNarrowMpc, [1.8, 0.0], pendulum, 3, false, set);
    println!("linearised: max |ΔU| = {worst:.1e}, {active} active");
    assert!(active > 3);
    let mut c = HeldMpc::new();
    set(&mut c).unwrap();
    let (lo, hi) = c.input_bounds();
    assert!((lo[0] - 2.0).abs() < 1e-12 && (hi[0] - 12.0).abs() < 1e-12);
}

#[test]
fn bad_bounds_are_errors_that_change_nothing() {
    let mut c = RateWideMpc::new();
    let mut x = [-4.0, -3.0];
    for _ in 0..5 {
        let s = c.step(&x).unwrap();
        x = di(x, s.u[0]);
    }
    let untouched = c.clone();
    let nan = f64::NAN;
    let cases: [(Result<(), MpcError>, MpcError); 6] = [
        (
            c.set_input_bounds(&[nan], &[1.0]),
            MpcError::InvalidBound(0),
        ),
        (
            c.set_input_bounds(&[-1.0], &[nan]),
            MpcError::InvalidBound(1),
        ),
        (
            c.set_input_bounds(&[0.5], &[0.4]),
            MpcError::InvalidBound(0),
        ),
        (
            c.set_input_bounds(&[INF], &[INF]),
            MpcError::InvalidBound(0),
        ),
        (
            c.set_rate_bounds(&[-0.1], &[-INF]),
            MpcError::InvalidBound(1),
        ),
        (
            c.set_rate_bounds(&[0.1], &[0.05]),
            MpcError::InvalidBound(0),
        ),
    ];
    for (got, want) in cases {
        assert_eq!(got, Err(want));
    }
    // A bound the declaration lacks: the QP has no row for it.
    let mut w = InputOnlyMpc::new();
    let mut s = SoftWideMpc::new();
    assert_eq!(
        s.set_state_bounds(&[-1.0, -0.4], &[INF, 0.4]),
        Err(MpcError::UndeclaredBound(0))
    );
    assert_eq!(
        s.set_state_bounds(&[-INF, -0.4], &[1.0, 0.4]),
        Err(MpcError::UndeclaredBound(2))
    );
    let _ = &mut w; // (InputOnlyMpc has no `set_state_bounds` at all: no state bounds declared.)
    assert!(
        MpcError::UndeclaredBound(2)
            .to_string()
            .contains("declare it")
    );
    // Nothing changed: the next steps equal those of the untouched copy.
    let mut u = untouched;
    for _ in 0..20 {
        let (s1, s2) = (c.step(&x).unwrap(), u.step(&x).unwrap());
        assert_eq!(s1, s2);
        x = di(x, s1.u[0]);
    }
}

/// Bounds in force, as the test sees them.
#[derive(Clone, Copy)]
struct Limits {
    u: (f64, f64),
    x: ([f64; 2], [f64; 2]),
    du: (f64, f64),
}

fn tol(b: f64, mag: f64) -> f64 {
    1e-8 * (1.0 + b.abs() + mag)
}

/// Every bound in force met by U, with x(1..N) recomputed from A, B (`next`).
fn check_feasible(
    u_seq: &[f64],
    x0: [f64; 2],
    u_prev: Option<f64>,
    l: &Limits,
    next: fn([f64; 2], f64) -> [f64; 2],
    stages: usize,
) -> Result<(), String> {
    for (k, u) in u_seq.iter().enumerate() {
        if *u < l.u.0 - tol(l.u.0, 0.0) || *u > l.u.1 + tol(l.u.1, 0.0) {
            return Err(format!("u({k}) = {u} outside {:?}", l.u));
        }
        let prev = if k == 0 { u_prev } else { Some(u_seq[k - 1]) };
        if let Some(p) = prev {
            let d = u - p;
            if d < l.du.0 - tol(l.du.0, p.abs()) || d > l.du.1 + tol(l.du.1, p.abs()) {
                return Err(format!("Δu({k}) = {d} outside {:?}", l.du));
            }
        }
    }
    let mut x = x0;
    for k in 0..stages {
        x = next(x, u_seq[k]);
        for i in 0..2 {
            let mag = x[i].abs() + 1.0;
            if x[i] < l.x.0[i] - tol(l.x.0[i], mag) || x[i] > l.x.1[i] + tol(l.x.1[i], mag) {
                return Err(format!(
                    "x{}({}) = {} outside [{}, {}]",
                    i + 1,
                    k + 1,
                    x[i],
                    l.x.0[i],
                    l.x.1[i]
                ));
            }
        }
    }
    Ok(())
}

/// Random bounds: sometimes lifted (±∞), input bounds around zero with |u| ≤ 1 feasible-ish.
fn random_limits(r: &mut Rng, rate: bool) -> Limits {
    let lift = |r: &mut Rng, v: f64| {
        if r.uni(0.0, 1.0) < 0.15 {
            v.signum() * INF
        } else {
            v
        }
    };
    let pair = |r: &mut Rng, a: f64, b: f64| {
        let (lo, hi) = (-r.uni(a, b), r.uni(a, b));
        (lift(r, lo), lift(r, hi))
    };
    let u = (-r.uni(0.2, 1.5), r.uni(0.2, 1.5));
    let x1 = pair(r, 2.0, 6.0);
    let x2 = pair(r, 0.3, 1.5);
    let du = if rate {
        (-r.uni(0.05, 0.5), r.uni(0.05, 0.5))
    } else {
        (-INF, INF)
    };
    Limits {
        u: (lift(r, u.0), lift(r, u.1)),
        x: ([x1.0, x2.0], [x1.1, x2.1]),
        du,
    }
}

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.5), r = [[0.1]], horizon = 10,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.3], du_max = [0.3],
    x_min = [-5.0, -1.0], x_max = [5.0, 1.0],
)]
pub struct FuzzRate;

/// Fuzz: random bound changes every few steps along warm-started closed loops with
/// disturbances, on the fixed path (`Wide`) and the general path with rate bounds
/// (`FuzzRate`); every `Solved` step meets the bounds in force.
#[test]
fn every_solved_step_meets_the_bounds_in_force() {
    let mut r = Rng(0x5eed_b0d5);
    let (mut solved, mut changes) = (0usize, 0usize);
    for run in 0..60 {
        let rate = run % 2 == 1;
        let mut fixed = WideMpc::new();
        let mut general = FuzzRateMpc::new();
        let mut x = [r.uni(-2.0, 2.0), r.uni(-0.3, 0.3)];
        let mut lim = Limits {
            u: (-1.0, 1.0),
            x: if rate {
                ([-5.0, -1.0], [5.0, 1.0])
            } else {
                ([-3.0, -0.5], [3.0, 0.5])
            },
            du: if rate { (-0.3, 0.3) } else { (-INF, INF) },
        };
        let mut u_prev = None;
        for k in 0..150 {
            if k % 7 == 3 {
                let l = random_limits(&mut r, rate);
                let res = if rate {
                    general
                        .set_input_bounds(&[l.u.0], &[l.u.1])
                        .and_then(|_| general.set_state_bounds(&l.x.0, &l.x.1))
                        .and_then(|_| general.set_rate_bounds(&[l.du.0], &[l.du.1]))
                } else {
                    fixed
                        .set_input_bounds(&[l.u.0], &[l.u.1])
                        .and_then(|_| fixed.set_state_bounds(&l.x.0, &l.x.1))
                };
                res.expect("valid random bounds");
                lim = l;
                changes += 1;
            }
            let (s, u_seq) = if rate {
                let s = general.step(&x).unwrap();
                (s, general.u_seq().to_vec())
            } else {
                let s = fixed.step(&x).unwrap();
                (s, fixed.u_seq().to_vec())
            };
            if s.status == MpcStatus::Solved {
                solved += 1;
                let stages = if rate { 10 } else { 20 };
                let next = di;
                if let Err(e) = check_feasible(
                    &u_seq,
                    x,
                    if rate { u_prev } else { None },
                    &lim,
                    next,
                    stages,
                ) {
                    panic!("run {run} step {k}: Solved but {e}");
                }
            }
            u_prev = Some(s.u[0]);
            x = di(x, s.u[0]);
            x[1] += r.uni(-0.05, 0.05);
            // Keep the loop in a region where the bounds matter.
            if x[0].abs() > 8.0 || x[1].abs() > 3.0 {
                x = [r.uni(-2.0, 2.0), 0.0];
            }
        }
    }
    println!("fuzz: {changes} bound changes, {solved} Solved steps checked");
    assert!(solved > 5000, "{solved}");
}
