//! The steady-state Kalman filter of `#[linear_mpc(observer = kalman, …)]` (issue 15.4):
//!
//! - its compile-time gain, covariance and predictor gain against the independent reference
//!   tests/fixtures/kalman_gains.json (SciPy's `solve_discrete_are`, written by
//!   scripts/gen_kalman_fixture.py), to 1e-9;
//! - output feedback: the MPC fed by the filter from noisy y (seeded LCG noise) on the double
//!   integrator with an unmeasured constant input disturbance reaches the reference with zero
//!   offset (offset-free), within its input bounds, and its estimate converges;
//! - a model stacked under `control_affine` (absolute y, u and estimate);
//! - run-time faults: a non-finite y is an error and leaves the estimate unchanged; `f32`;
//! - no allocation in `observe`, `step`, `predict`, `step_output`.
#![deny(warnings)]
#![allow(clippy::needless_range_loop)]

use mpc::controller::{MpcError, MpcStatus};
use serde_json::Value;

#[mpc::linear_mpc(
    a = [[1.0, 0.1, 0.0], [-0.2, 0.95, 0.1], [0.0, 0.0, 0.9]],
    b = [[0.0], [0.0], [0.1]],
    c = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
    q = diag(1.0, 1.0, 1.0),
    r = [[0.1]],
    horizon = 10,
    u_min = [-1.0],
    u_max = [1.0],
    observer = kalman,
    process_noise = [[0.01, 0.002, 0.0], [0.002, 0.02, 0.0], [0.0, 0.0, 0.005]],
    measurement_noise = [0.04, 0.01],
)]
pub struct KfThree;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    c = [[1.0, 0.0]],
    q = diag(1.0, 0.1),
    r = [[0.1]],
    horizon = 20,
    u_min = [-2.0],
    u_max = [2.0],
    y_ref = [0.5],
    offset_free = true,
    process_noise = [1e-6, 1e-4],
    measurement_noise = [1e-4],
    disturbance_noise = [1e-3],
)]
pub struct KfDoubleIntegrator;

fn fixture() -> Value {
    let text = include_str!("fixtures/kalman_gains.json");
    serde_json::from_str(text).expect("kalman_gains.json parses")
}

/// A fixture matrix, row-major.
fn flat(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("matrix")
        .iter()
        .flat_map(|row| {
            row.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect::<Vec<_>>()
        })
        .collect()
}

fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(1e-300f64, |a, v| a.max(v.abs()));
    let worst = got
        .iter()
        .zip(want)
        .fold(0.0f64, |a, (g, w)| a.max((g - w).abs()));
    println!(
        "{what}: largest difference from SciPy {worst:.2e} (largest entry {scale:.3e}; tolerance 1e-9 of it)"
    );
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-9 * scale,
            "{what}[{i}]: compile time {g}, SciPy {w} (difference {:.3e})",
            (g - w).abs()
        );
    }
}

/// The gains of both declarations against SciPy, and the declarations against the fixture's
/// data (so a change of one without the other is caught).
#[test]
fn gains_match_scipy() {
    let fx = fixture();
    let plants = &fx["plants"];
    type Tabs = (
        &'static [f64],
        &'static [f64],
        &'static [f64],
        &'static [f64],
        &'static [f64],
        &'static [f64],
        usize,
    );
    let cases: [(&str, Tabs); 2] = [
        (
            "KfThree",
            (
                &KfThree::A,
                &KfThree::B,
                &KfThree::C,
                &KfThree::KALMAN_P,
                &KfThree::KALMAN_GAIN,
                &KfThree::KALMAN_PREDICTOR_GAIN,
                KfThree::KALMAN_NE,
            ),
        ),
        (
            "KfDoubleIntegrator",
            (
                &KfDoubleIntegrator::A,
                &KfDoubleIntegrator::B,
                &KfDoubleIntegrator::C,
                &KfDoubleIntegrator::KALMAN_P,
                &KfDoubleIntegrator::KALMAN_GAIN,
                &KfDoubleIntegrator::KALMAN_PREDICTOR_GAIN,
                KfDoubleIntegrator::KALMAN_NE,
            ),
        ),
    ];
    for (name, (a, b, c, p, m, l, ne)) in cases {
        let f = &plants[name];
        assert_eq!(
            a,
            &flat(&f["a"])[..],
            "{name}: A differs from the fixture's"
        );
        assert_eq!(b, &flat(&f["b"])[..], "{name}: B");
        assert_eq!(c, &flat(&f["c"])[..], "{name}: C");
        assert_eq!(ne as u64, f["ne"].as_u64().unwrap(), "{name}: NE");
        assert_close(p, &flat(&f["p"]), &format!("{name}: KALMAN_P"));
        assert_close(m, &flat(&f["m"]), &format!("{name}: KALMAN_GAIN"));
        assert_close(l, &flat(&f["l"]), &format!("{name}: KALMAN_PREDICTOR_GAIN"));
    }
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants) and Box–Muller normals:
/// deterministic noise without a crate.
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// One closed-loop run of the double integrator x(k+1) = Ax + B(u + d) from rest, measured
/// y = x1 + σ·n(k) for the first `noisy` steps and exactly afterwards.
struct Run {
    /// The true output at each step.
    y: Vec<f64>,
    /// The largest |u|.
    max_u: f64,
    /// The largest state-estimation error over the last 100 noisy steps (‖x − x̂‖∞; the speed,
    /// differentiated from the noisy position, dominates).
    est_err: f64,
    /// |d̂ − d| at the end.
    d_err: f64,
    /// Steps not `Solved`.
    unsolved: usize,
}

fn run(d: f64, sigma: f64, noisy: usize, quiet: usize, seed: u64) -> Run {
    let mut ctrl = KfDoubleIntegratorMpc::new();
    let mut rng = Lcg(seed);
    let (a, b) = (KfDoubleIntegrator::A, KfDoubleIntegrator::B);
    let mut x = [0.0f64, 0.0];
    let mut out = Run {
        y: Vec::new(),
        max_u: 0.0,
        est_err: 0.0,
        d_err: 0.0,
        unsolved: 0,
    };
    for k in 0..noisy + quiet {
        let noise = if k < noisy { sigma * rng.normal() } else { 0.0 };
        let y = [x[0] + noise];
        let xh = ctrl.observe(&y).unwrap();
        if k + 100 >= noisy && k < noisy {
            let e = (x[0] - xh[0]).abs().max((x[1] - xh[1]).abs());
            out.est_err = out.est_err.max(e);
        }
        let s = ctrl.step(&xh).unwrap();
        ctrl.predict(&s.u).unwrap();
        if s.status != MpcStatus::Solved {
            out.unsolved += 1;
        }
        let u = s.u[0];
        assert!(u.is_finite());
        out.max_u = out.max_u.max(u.abs());
        out.y.push(x[0]);
        x = [
            a[0] * x[0] + a[1] * x[1] + b[0] * (u + d),
            a[2] * x[0] + a[3] * x[1] + b[1] * (u + d),
        ];
    }
    out.d_err = (ctrl.disturbance()[0] - d).abs();
    out
}

/// Output feedback with an unmeasured input disturbance d = 0.3 and measurement noise
/// σ = 0.01 (the declared V = 1e-4): the mean output over the last noisy steps is at the
/// reference to within the noise's averaging, every input within |u| ≤ 2, and once the noise
/// stops the output settles at the reference exactly (zero offset) and d̂ = d.
#[test]
fn noisy_output_feedback_reaches_zero_offset() {
    let (d, y_ref) = (0.3, 0.5);
    let r = run(d, 0.01, 600, 400, 0x5eed);
    assert!(r.max_u <= 2.0 + 1e-12, "input bound violated: {}", r.max_u);
    assert_eq!(r.unsolved, 0, "every step should be solved");
    let tail = &r.y[400..600];
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!(
        (mean - y_ref).abs() < 5e-3,
        "mean output over the noisy tail {mean}, reference {y_ref}"
    );
    assert!(
        r.est_err < 0.1,
        "estimation error over the noisy tail {}",
        r.est_err
    );
    let last = *r.y.last().unwrap();
    assert!(
        (last - y_ref).abs() < 1e-7,
        "final offset {:.3e} after the noise stopped",
        last - y_ref
    );
    assert!(
        r.d_err < 1e-6,
        "disturbance estimate off by {:.3e}",
        r.d_err
    );
}

/// Without noise the same loop is exact: zero offset with and without the disturbance, and a
/// KfThree regulator (no offset-free, two outputs) drives its state to 0 through `step_output`.
#[test]
fn exact_measurements_converge() {
    for d in [0.0, -0.5] {
        let r = run(d, 0.0, 0, 800, 1);
        let last = *r.y.last().unwrap();
        assert!((last - 0.5).abs() < 1e-7, "d = {d}: final y {last}");
        assert!(r.max_u <= 2.0 + 1e-12);
    }
    let mut c = KfThreeMpc::new();
    let (a, b) = (KfThree::A, KfThree::B);
    let mut x = [1.0, -0.5, 0.3];
    for _ in 0..300 {
        let y = [x[0], x[2]];
        let s = c.step_output(&y).unwrap();
        assert!(s.u[0].abs() <= 1.0 + 1e-12);
        let mut nx = [0.0; 3];
        for i in 0..3 {
            nx[i] = (0..3).map(|j| a[i * 3 + j] * x[j]).sum::<f64>() + b[i] * s.u[0];
        }
        x = nx;
    }
    assert!(x.iter().all(|v| v.abs() < 1e-6), "{x:?}");
    let e = c.state_estimate();
    assert!((0..3).all(|i| (e[i] - x[i]).abs() < 1e-6), "{e:?} vs {x:?}");
}

/// A non-finite measurement is an error naming its entry and changes nothing; `reset` and
/// `set_state_estimate`; the `f32` controller runs the same filter.
#[test]
fn faults_and_f32() {
    let mut c = KfDoubleIntegratorMpc::new();
    c.step_output(&[0.1]).unwrap();
    let before = c.state_estimate();
    assert_eq!(c.observe(&[f64::NAN]), Err(MpcError::NonFiniteOutput(0)));
    assert_eq!(
        c.step_output(&[f64::INFINITY]).map(|s| s.u),
        Err(MpcError::NonFiniteOutput(0))
    );
    assert_eq!(c.state_estimate(), before, "unchanged after the errors");
    assert_eq!(c.predict(&[f64::NAN]), Err(MpcError::NonFiniteInput(0)));
    assert_eq!(c.state_estimate(), before);
    c.set_state_estimate(&[0.2, 0.0]).unwrap();
    assert_eq!(c.state_estimate(), [0.2, 0.0]);
    assert!(c.set_state_estimate(&[f64::NAN, 0.0]).is_err());
    c.reset();
    assert_eq!(c.state_estimate(), [0.0, 0.0]);
    assert_eq!(c.disturbance(), &[0.0]);

    let mut c32 = KfDoubleIntegratorMpc::<f32>::default();
    let mut x = [0.0f32, 0.0];
    for _ in 0..600 {
        let s = c32.step_output(&[x[0]]).unwrap();
        let u = s.u[0] + 0.3;
        x = [x[0] + 0.1 * x[1] + 0.005 * u, x[1] + 0.1 * u];
    }
    assert!((x[0] - 0.5).abs() < 1e-3, "f32: y = {}", x[0]);
}

/// The pendulum (2.150) held at 1 rad by the MPC stacked under `control_affine` (linearised at
/// x* = (1, 0), u* = 9.81 sin 1), fed by the Kalman filter from the measured angle alone: y, u
/// and the estimate are absolute. The nonlinear plant with an input disturbance of 0.5 settles
/// at the reference (offset-free absorbs the disturbance and the linearisation error).
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [1.0, 0.0],
    operating_input = [8.254830360965467],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(
    sample_time = 0.05, c = [[1.0, 0.0]], q = diag(10.0, 1.0), r = [[0.1]], horizon = 30,
    u_min = [-20.0], u_max = [20.0], y_ref = [1.0], offset_free = true,
    process_noise = [1e-6, 1e-4], measurement_noise = [1e-4], disturbance_noise = [1e-2],
)]
pub struct HeldMeasured;

#[test]
fn stacked_model_in_absolute_values() {
    let rk4 = |x: [f64; 2], u: f64, h: f64| {
        let f = |x: [f64; 2]| [x[1], -9.81 * x[0].sin() + u];
        let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
        let k1 = f(x);
        let k2 = f(add(x, k1, h / 2.0));
        let k3 = f(add(x, k2, h / 2.0));
        let k4 = f(add(x, k3, h));
        [
            x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        ]
    };
    let mut c = HeldMeasuredMpc::new();
    c.set_state_estimate(&[0.7, 0.0]).unwrap();
    assert_eq!(c.state_estimate(), [0.7, 0.0]);
    let mut x = [0.7, 0.0];
    for _ in 0..600 {
        let s = c.step_output(&[x[0]]).unwrap();
        assert!(s.status.is_solved(), "{:?}", s.status);
        for _ in 0..10 {
            x = rk4(x, s.u[0] + 0.5, 0.005);
        }
    }
    assert!((x[0] - 1.0).abs() < 1e-6, "settles at {x:?}");
    let e = c.state_estimate();
    assert!((e[0] - x[0]).abs() < 1e-6, "estimate {e:?}, state {x:?}");
}

/// A global allocator counting the allocations of the thread that asks (as tests/step_alloc.rs).
struct Counting;
static ALLOCS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
thread_local! {
    static COUNT_HERE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        if COUNT_HERE.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        }
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, new: usize) -> *mut u8 {
        if COUNT_HERE.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        }
        unsafe { std::alloc::System.realloc(p, l, new) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// `observe`, `step`, `predict` and `step_output` allocate nothing.
#[test]
fn output_feedback_does_not_allocate() {
    let mut c = KfDoubleIntegratorMpc::new();
    let mut k3 = KfThreeMpc::new();
    let mut rng = Lcg(7);
    let (mut x, mut x3) = ([0.0f64, 0.0], [1.0f64, -0.5, 0.3]);
    COUNT_HERE.with(|f| f.set(true));
    let before = ALLOCS.load(std::sync::atomic::Ordering::SeqCst);
    for _ in 0..200 {
        let xh = c.observe(&[x[0] + 0.01 * rng.normal()]).unwrap();
        let u = c.step(&xh).unwrap().u[0];
        c.predict(&[u]).unwrap();
        x = [
            x[0] + 0.1 * x[1] + 0.005 * (u + 0.3),
            x[1] + 0.1 * (u + 0.3),
        ];
        let u3 = k3.step_output(&[x3[0], x3[2]]).unwrap().u[0];
        x3 = [
            x3[0] + 0.1 * x3[1],
            -0.2 * x3[0] + 0.95 * x3[1] + 0.1 * x3[2],
            0.9 * x3[2] + 0.1 * u3,
        ];
    }
    let n = ALLOCS.load(std::sync::atomic::Ordering::SeqCst) - before;
    COUNT_HERE.with(|f| f.set(false));
    assert_eq!(n, 0, "allocations in 200 output-feedback steps");
}

/// The Kalman filter of the offset-free model composed with each other feature: from exact
/// measurements of y = x1 alone, with the input disturbance 0.1, every controller reaches the
/// reference 0.5 with no offset and estimates d.
macro_rules! composed {
    ($plant:ident, $ctrl:ident, $test:ident $(, $($extra:tt)*)?) => {
        #[mpc::linear_mpc(
            a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], c = [[1.0, 0.0]],
            q = diag(1.0, 0.1), r = [[0.1]], horizon = 20, y_ref = [0.5], offset_free = true,
            process_noise = [1e-6, 1e-4], measurement_noise = [1e-4], disturbance_noise = [1e-3]
            $(, $($extra)*)?
        )]
        pub struct $plant;

        #[test]
        fn $test() {
            let mut c = $ctrl::new();
            let (mut x, d) = ([0.0f64, 0.0], 0.1);
            for _ in 0..800 {
                let u = c.step_output(&[x[0]]).unwrap().u[0];
                x = [x[0] + 0.1 * x[1] + 0.005 * (u + d), x[1] + 0.1 * (u + d)];
            }
            assert!((x[0] - 0.5).abs() < 1e-7, "{}: y = {}", stringify!($plant), x[0]);
            assert!((c.disturbance()[0] - d).abs() < 1e-6, "{}: d̂ = {:?}", stringify!($plant), c.disturbance());
        }
    };
}

composed!(
    KfUb,
    KfUbMpc,
    with_input_bounds,
    u_min = [-2.0],
    u_max = [2.0]
);
composed!(
    KfXb,
    KfXbMpc,
    with_state_bounds,
    x_min = [-5.0, -5.0],
    x_max = [5.0, 5.0]
);
composed!(
    KfSoft,
    KfSoftMpc,
    with_soft_bounds,
    soft_penalty = 1e4,
    x_min = [-1e30, -3.0],
    x_max = [1e30, 3.0]
);
composed!(
    KfRate,
    KfRateMpc,
    with_rate_bounds,
    du_min = [-0.5],
    du_max = [0.5]
);
composed!(KfTNone, KfTNoneMpc, with_terminal_none, terminal = none);
composed!(KfTEq, KfTEqMpc, with_terminal_equality, terminal = equality);
composed!(KfPre, KfPreMpc, with_prestabilization, prestabilize = true);
composed!(KfCheck, KfCheckMpc, with_self_check, self_check = true);
