//! Trust what the compiler emits: every step a generated controller reports `Solved` returns an
//! input sequence U that meets every declared constraint — input, rate, state and output bounds
//! (soft ones up to the reported slack), terminal equality — with the predicted states
//! recomputed here, independently of the controller's tables, from the declared A and B
//! (and the disturbance estimate of the offset-free model).
//!
//! Seeded closed loops, warm-started, with random disturbances, reference changes and the odd
//! reset, on controllers covering every feature, in `f64` and `f32`. Tolerance: the solver's
//! feasibility tolerance (1e-9 relative in f64, 1e-5 in f32) relative to 1 + |bound| + the
//! magnitude of the predicted quantity (|A|·|x| + |B|·|u| + |e| propagated, with |u| including
//! the prestabilised free input U is formed from, [`free_inputs`]), which bounds the rounding
//! of any way of computing it.
//!
//! `cargo test --test mpc_solved_feasible`; the long run: `… -- --ignored` (`ONLY=AftiPre` runs
//! one spec).
//! Regression of issue 11, item 0 (warm-started `Solved` answers broke rate bounds).

#![allow(clippy::needless_range_loop)]

use mpc::controller::MpcStatus;

/// xorshift64*.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn uni(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

// ---------------------------------------------------------------------------------------------
// Controllers, one per feature combination.

/// The issue's case: rate bounds on a short horizon (general path, warm-started).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 6,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.2], du_max = [0.2],
)]
pub struct RateDi;

/// Hard state bounds with a state reference (fixed path, then the general path).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-3.0, -0.5], x_max = [3.0, 0.5],
    x_ref = [0.0, 0.0],
)]
pub struct StateDi;

/// Soft state bounds with rate bounds.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 15,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.3], du_max = [0.3],
    x_min = [-1e30, -0.4], x_max = [1e30, 0.4], soft_penalty = 1e3,
)]
pub struct SoftRateDi;

/// Output bounds (hard) with a state reference, no terminal weight (the seed's indexing).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.1, 0.98]], b = [[0.0], [0.1]], c = [[1.0, 0.5]],
    q = diag(1.0, 0.1), r = [[0.05]], horizon = 12, terminal = none,
    u_min = [-2.0], u_max = [2.0], y_min = [-1.0], y_max = [1.2], x_ref = [0.5, 0.0],
)]
pub struct OutputDi;

/// Terminal equality x(N) = x_r with a reference.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 25, terminal = equality,
    u_min = [-1.0], u_max = [1.0], x_ref = [0.0, 0.0],
)]
pub struct EqDi;

/// Prestabilisation (input bounds become rows), two inputs, state bounds, reference.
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

/// Offset-free output tracking with rate bounds and soft output bounds.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.01]], horizon = 15,
    u_min = [-5.0], u_max = [5.0], du_min = [-1.0], du_max = [1.0],
    y_min = [-1.5], y_max = [1.5], soft_penalty = 1e3,
    y_ref = [1.0], offset_free = true,
)]
pub struct OffsetFreeDi;

/// Two inputs, four states: state and rate bounds, terminal Riccati weight.
#[mpc::linear_mpc(
    a = [[1.0, 0.1, 0.0, 0.0], [-0.2, 0.97, 0.1, 0.0], [0.0, 0.0, 1.0, 0.1], [0.1, 0.0, -0.2, 0.97]],
    b = [[0.0, 0.0], [0.1, 0.0], [0.0, 0.0], [0.0, 0.1]],
    q = diag(1.0, 0.1, 1.0, 0.1), r = diag(0.1, 0.1), horizon = 10,
    u_min = [-1.0, -1.0], u_max = [1.0, 1.0], du_min = [-0.4, -0.4], du_max = [0.4, 0.4],
    x_min = [-2.0, -1.0, -2.0, -1.0], x_max = [2.0, 1.0, 2.0, 1.0],
)]
pub struct TwoMasses;

// ---------------------------------------------------------------------------------------------
// The independent check.

/// The declared problem, as the test reads it (from the declaration, not the tables).
struct Spec {
    a: &'static [f64],
    b: &'static [f64],
    /// C (ny×n), empty: none.
    c: &'static [f64],
    n: usize,
    m: usize,
    horizon: usize,
    u_min: &'static [f64],
    u_max: &'static [f64],
    /// Empty: no rate bounds.
    du: &'static [f64],
    /// State bounds, empty: none (±1e30: none for that entry).
    x_min: &'static [f64],
    x_max: &'static [f64],
    y_min: &'static [f64],
    y_max: &'static [f64],
    /// State and output bounds are soft (met up to the reported slack).
    soft: bool,
    /// Stages k with state/output bounds: 1..=last.
    last_stage: usize,
    terminal_equality: bool,
    /// Prestabilised (u = −K(x − x_r) + z, K the LQR gain of these diagonal Q and R):
    /// the controller forms U from terms as large as that free input (see [`free_inputs`]).
    prestab: Option<(&'static [f64], &'static [f64])>,
}

const NONE: f64 = 1e30;

/// What a checked step needs.
struct Seen<'a> {
    x0: &'a [f64],
    u_seq: &'a [f64],
    /// u(−1) the rate bounds of the first move are measured from.
    u_prev: &'a [f64],
    /// Disturbance estimate d̂ (input disturbance, the model is x⁺ = Ax + B(u + d̂)); empty: 0.
    d_hat: &'a [f64],
    x_ref: &'a [f64],
    max_slack: f64,
}

/// Largest violation of a declared constraint, relative to its tolerance (> 1: violated), and
/// which.
fn worst(spec: &Spec, s: &Seen<'_>, rel: f64) -> (f64, String) {
    let (n, m, nh) = (spec.n, spec.m, spec.horizon);
    let mut worst = (0.0f64, String::new());
    let mut note = |v: f64, mag: f64, what: &dyn Fn() -> String| {
        let r = v / (rel * (1.0 + mag));
        if r > worst.0 {
            worst = (r, what());
        }
    };
    // below: b − value (lower bound), above: value − b.
    let mut bound =
        |lo: f64, hi: f64, val: f64, mag: f64, slack: f64, what: &dyn Fn() -> String| {
            if lo > -NONE {
                note(lo - slack - val, mag + lo.abs(), what);
            }
            if hi < NONE {
                note(val - hi - slack, mag + hi.abs(), what);
            }
        };
    let u = |k: usize, j: usize| s.u_seq[k * m + j];
    let uf = free_inputs(spec, s);
    // The size of the terms U is formed from: |u|, and with prestabilisation the free input and
    // the offset z = u − u_free as well.
    let u_mag = |k: usize, j: usize| match &uf {
        Some(f) => u(k, j).abs() + f[k * m + j].abs() + (u(k, j) - f[k * m + j]).abs(),
        None => u(k, j).abs(),
    };
    for k in 0..nh {
        for j in 0..m {
            bound(spec.u_min[j], spec.u_max[j], u(k, j), 0.0, 0.0, &|| {
                format!("u({k})[{j}]")
            });
            if !spec.du.is_empty() {
                let prev = if k == 0 { s.u_prev[j] } else { u(k - 1, j) };
                let (lo, hi) = (spec.du[2 * j], spec.du[2 * j + 1]);
                let mag = prev.abs() + u(k, j).abs();
                bound(lo, hi, u(k, j) - prev, mag, 0.0, &|| {
                    format!("Δu({k})[{j}]")
                });
            }
        }
    }
    // Predicted states, and their magnitudes |A|·|x| + |B|·(|u| + |d̂|).
    let d = |j: usize| if s.d_hat.is_empty() { 0.0 } else { s.d_hat[j] };
    let mut x = s.x0.to_vec();
    let mut mag: Vec<f64> = x.iter().map(|v| v.abs()).collect();
    let slack = if spec.soft { s.max_slack } else { 0.0 };
    let ny = if spec.c.is_empty() {
        0
    } else {
        spec.c.len() / n
    };
    for k in 1..=nh {
        let (mut xn, mut mn) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            for l in 0..n {
                xn[i] += spec.a[i * n + l] * x[l];
                mn[i] += spec.a[i * n + l].abs() * mag[l];
            }
            for j in 0..m {
                xn[i] += spec.b[i * m + j] * (u(k - 1, j) + d(j));
                mn[i] += spec.b[i * m + j].abs() * (u_mag(k - 1, j) + d(j).abs());
            }
        }
        (x, mag) = (xn, mn);
        if k <= spec.last_stage {
            for i in 0..spec.x_min.len() {
                bound(spec.x_min[i], spec.x_max[i], x[i], mag[i], slack, &|| {
                    format!("x({k})[{i}]")
                });
            }
            for r in 0..if spec.y_min.is_empty() { 0 } else { ny } {
                let (mut y, mut my) = (0.0, 0.0);
                for i in 0..n {
                    y += spec.c[r * n + i] * x[i];
                    my += spec.c[r * n + i].abs() * mag[i];
                }
                bound(spec.y_min[r], spec.y_max[r], y, my, slack, &|| {
                    format!("y({k})[{r}]")
                });
            }
        }
    }
    if spec.terminal_equality {
        for i in 0..n {
            let e = (x[i] - s.x_ref[i]).abs();
            note(e, mag[i] + s.x_ref[i].abs(), &|| format!("x(N)[{i}] = x_r"));
        }
    }
    worst
}

/// With prestabilisation, the free inputs u_f(k) = −K(x_f(k) − x_r) (u_r = 0 here) along the free
/// response x_f(k + 1) = A x_f(k) + B u_f(k), x_f(0) = x0 (K from the runtime's DARE on the
/// declared A, B, Q, R; it only sizes the tolerance, the checked values do not use it).
///
/// The controller's U is T_z z + T_p p, the prestabilised free input plus the optimised offset;
/// far from the reference the free input is many times |u| (AFTI-16 at x = [107, −0.4, −25, 8]:
/// |u_f| up to 200 on bounds of 25), and in f32 its rounding moves the predicted states by more
/// than |B|·|u| accounts for (the long run's AftiPre f32 case: x(8)[1] 1.17× a tolerance
/// without this term, on a problem the f64 controller reports infeasible).
fn free_inputs(spec: &Spec, s: &Seen<'_>) -> Option<Vec<f64>> {
    let (q, r) = spec.prestab?;
    let (n, m) = (spec.n, spec.m);
    let (mut qm, mut rm) = (vec![0.0; n * n], vec![0.0; m * m]);
    for i in 0..n {
        qm[i * n + i] = q[i];
    }
    for j in 0..m {
        rm[j * m + j] = r[j];
    }
    let (mut p, mut k) = (vec![0.0; n * n], vec![0.0; m * n]);
    let mut work = vec![0.0; mpc::__private::riccati::dare_work_len(n, m)];
    mpc::__private::riccati::dare(spec.a, spec.b, &qm, &rm, n, m, &mut p, &mut k, &mut work)
        .expect("the declared pair is stabilisable");
    let mut x = s.x0.to_vec();
    let mut uf = vec![0.0; spec.horizon * m];
    for st in 0..spec.horizon {
        let u = &mut uf[st * m..(st + 1) * m];
        for j in 0..m {
            u[j] = -(0..n)
                .map(|i| k[j * n + i] * (x[i] - s.x_ref[i]))
                .sum::<f64>();
        }
        let mut xn = vec![0.0; n];
        for i in 0..n {
            xn[i] = (0..n).map(|l| spec.a[i * n + l] * x[l]).sum::<f64>()
                + (0..m).map(|j| spec.b[i * m + j] * u[j]).sum::<f64>();
        }
        x = xn;
    }
    Some(uf)
}

// ---------------------------------------------------------------------------------------------
// The closed loops.

/// A generated controller as the loop drives it, in f64 at its interface.
trait Ctl {
    /// None: the state left the controller's range (the loop diverged; it restarts).
    fn step(&mut self, x: &[f64]) -> Option<(MpcStatus, u32, f64)>;
    fn u_seq(&self) -> Vec<f64>;
    fn reset(&mut self);
    /// The disturbance estimate (empty without an observer).
    fn d_hat(&self) -> Vec<f64>;
    /// The state and input references in use (zeros without tracking).
    fn refs(&self) -> (Vec<f64>, Vec<f64>);
    /// A new random reference (nothing without tracking).
    fn change_reference(&mut self, rng: &mut Rng);
}

macro_rules! ctl {
    ($ctrl:ident, $t:ty, $n:literal, $m:literal, refs: $refs:tt, dist: $dist:tt) => {
        impl Ctl for $ctrl<$t> {
            fn step(&mut self, x: &[f64]) -> Option<(MpcStatus, u32, f64)> {
                let x: [$t; $n] = core::array::from_fn(|i| x[i] as $t);
                match $ctrl::<$t>::step(self, &x) {
                    Ok(s) => Some((s.status, s.iterations, s.max_slack as f64)),
                    Err(mpc::controller::MpcError::StateOutOfRange(_)) => None,
                    Err(e) => panic!("{e}"),
                }
            }
            fn u_seq(&self) -> Vec<f64> {
                $ctrl::<$t>::u_seq(self).iter().map(|v| *v as f64).collect()
            }
            fn reset(&mut self) {
                $ctrl::<$t>::reset(self)
            }
            fn d_hat(&self) -> Vec<f64> {
                ctl!(@dist $dist, self)
            }
            fn refs(&self) -> (Vec<f64>, Vec<f64>) {
                ctl!(@refs $refs, self, $n, $m)
            }
            fn change_reference(&mut self, rng: &mut Rng) {
                ctl!(@change $refs, self, rng, $t, $n, $m)
            }
        }
    };
    (@dist yes, $s:ident) => { $s.disturbance().iter().map(|v| *v as f64).collect() };
    (@dist no, $s:ident) => { Vec::new() };
    (@refs none, $s:ident, $n:literal, $m:literal) => { (vec![0.0; $n], vec![0.0; $m]) };
    (@refs $any:tt, $s:ident, $n:literal, $m:literal) => {{
        let (x, u) = $s.reference();
        (x.iter().map(|v| *v as f64).collect(), u.iter().map(|v| *v as f64).collect())
    }};
    (@change none, $s:ident, $rng:ident, $t:ty, $n:literal, $m:literal) => {{
        let _ = $rng;
    }};
    // A state reference at rest on the first coordinate(s) (steady for the double
    // integrators' position), zero input reference.
    (@change state, $s:ident, $rng:ident, $t:ty, $n:literal, $m:literal) => {{
        let mut x = [0.0 as $t; $n];
        x[0] = $rng.uni(-1.5, 1.5) as $t;
        $s.set_reference(&x, &[0.0 as $t; $m]).unwrap();
    }};
    (@change afti, $s:ident, $rng:ident, $t:ty, $n:literal, $m:literal) => {{
        let mut x = [0.0 as $t; $n];
        x[3] = $rng.uni(-10.0, 10.0) as $t;
        $s.set_reference(&x, &[0.0 as $t; $m]).unwrap();
    }};
    (@change output, $s:ident, $rng:ident, $t:ty, $n:literal, $m:literal) => {{
        $s.set_output_reference(&[$rng.uni(-1.2, 1.2) as $t]).unwrap();
    }};
}

ctl!(RateDiMpc, f64, 2, 1, refs: none, dist: no);
ctl!(RateDiMpc, f32, 2, 1, refs: none, dist: no);
ctl!(StateDiMpc, f64, 2, 1, refs: state, dist: no);
ctl!(StateDiMpc, f32, 2, 1, refs: state, dist: no);
ctl!(SoftRateDiMpc, f64, 2, 1, refs: none, dist: no);
ctl!(SoftRateDiMpc, f32, 2, 1, refs: none, dist: no);
ctl!(OutputDiMpc, f64, 2, 1, refs: state, dist: no);
ctl!(OutputDiMpc, f32, 2, 1, refs: state, dist: no);
ctl!(EqDiMpc, f64, 2, 1, refs: state, dist: no);
ctl!(EqDiMpc, f32, 2, 1, refs: state, dist: no);
ctl!(AftiPreMpc, f64, 4, 2, refs: afti, dist: no);
ctl!(AftiPreMpc, f32, 4, 2, refs: afti, dist: no);
ctl!(OffsetFreeDiMpc, f64, 2, 1, refs: output, dist: yes);
ctl!(OffsetFreeDiMpc, f32, 2, 1, refs: output, dist: yes);
ctl!(TwoMassesMpc, f64, 4, 2, refs: none, dist: no);
ctl!(TwoMassesMpc, f32, 4, 2, refs: none, dist: no);

/// Counts of one closed loop.
#[derive(Default, Debug, Clone, Copy)]
struct Tally {
    steps: usize,
    solved: usize,
    constrained: usize,
    restarts: usize,
    worst: f64,
}

/// The plant: the declared model plus an unmodelled input disturbance (piecewise constant) and
/// occasional kicks of the state; the controller is warm-started along it.
#[allow(clippy::too_many_arguments)]
fn closed_loop(
    ctl: &mut dyn Ctl,
    spec: &Spec,
    x_scale: &[f64],
    rel: f64,
    seed: u64,
    steps: usize,
    name: &str,
) -> Tally {
    let (n, m) = (spec.n, spec.m);
    let mut rng = Rng(seed);
    let mut x: Vec<f64> = x_scale.iter().map(|s| rng.uni(-s, *s)).collect();
    let mut load = vec![0.0; m];
    let mut u_prev: Option<Vec<f64>> = None;
    let mut t = Tally::default();
    for k in 0..steps {
        match rng.below(40) {
            0 => ctl.change_reference(&mut rng),
            1 => {
                for (xi, s) in x.iter_mut().zip(x_scale) {
                    *xi += rng.uni(-s, *s);
                }
            }
            2 => load.iter_mut().for_each(|l| *l = rng.uni(-0.3, 0.3)),
            3 if rng.below(4) == 0 => {
                ctl.reset();
                u_prev = None;
            }
            _ => {}
        }
        let Some((status, iterations, max_slack)) = ctl.step(&x) else {
            // Diverged beyond the controller's range (after infeasible steps): start again.
            x = x_scale.iter().map(|s| rng.uni(-s, *s)).collect();
            ctl.reset();
            u_prev = None;
            t.restarts += 1;
            continue;
        };
        let u_seq = ctl.u_seq();
        let (x_ref, u_ref) = ctl.refs();
        t.steps += 1;
        if status == MpcStatus::Solved {
            t.solved += 1;
            t.constrained += usize::from(iterations > 0);
            let d_hat = ctl.d_hat();
            let first_from = u_prev.clone().unwrap_or(u_ref);
            let seen = Seen {
                x0: &x,
                u_seq: &u_seq,
                u_prev: &first_from,
                d_hat: &d_hat,
                x_ref: &x_ref,
                max_slack,
            };
            let (w, what) = worst(spec, &seen, rel);
            t.worst = t.worst.max(w);
            assert!(
                w <= 1.0,
                "{name} seed {seed} step {k}: Solved but {what} violated ({w:.3e}× the \
                 tolerance); x = {x:?}, u_prev = {first_from:?}, U = {u_seq:?}, \
                 {iterations} active-set changes, max_slack = {max_slack:e}"
            );
        }
        // The plant moves with the applied input, the load and a little noise.
        let u = &u_seq[..m];
        let mut xn = vec![0.0; n];
        for i in 0..n {
            for l in 0..n {
                xn[i] += spec.a[i * n + l] * x[l];
            }
            for j in 0..m {
                xn[i] += spec.b[i * m + j] * (u[j] + load[j]);
            }
            xn[i] += 0.01 * x_scale[i] * rng.uni(-1.0, 1.0);
        }
        x = xn;
        u_prev = Some(u.to_vec());
    }
    t
}

/// The specs, read from the declarations above.
/// The fields a spec leaves at "none": no C, no rate, state or output bounds, hard, no
/// terminal equality.
const NO_EXTRAS: Spec = Spec {
    a: &[],
    b: &[],
    c: &[],
    n: 0,
    m: 0,
    horizon: 0,
    u_min: &[],
    u_max: &[],
    du: &[],
    x_min: &[],
    x_max: &[],
    y_min: &[],
    y_max: &[],
    soft: false,
    last_stage: 0,
    terminal_equality: false,
    prestab: None,
};

fn specs() -> Vec<(&'static str, Spec)> {
    const U1: &[f64] = &[-1.0];
    const U1X: &[f64] = &[1.0];
    vec![
        (
            "RateDi",
            Spec {
                a: &RateDi::A,
                b: &RateDi::B,
                n: 2,
                m: 1,
                horizon: 6,
                u_min: U1,
                u_max: U1X,
                du: &[-0.2, 0.2],
                last_stage: 6,
                ..NO_EXTRAS
            },
        ),
        (
            "StateDi",
            Spec {
                a: &StateDi::A,
                b: &StateDi::B,
                n: 2,
                m: 1,
                horizon: 20,
                u_min: U1,
                u_max: U1X,
                x_min: &[-3.0, -0.5],
                x_max: &[3.0, 0.5],
                last_stage: 20,
                ..NO_EXTRAS
            },
        ),
        (
            "SoftRateDi",
            Spec {
                a: &SoftRateDi::A,
                b: &SoftRateDi::B,
                n: 2,
                m: 1,
                horizon: 15,
                u_min: U1,
                u_max: U1X,
                du: &[-0.3, 0.3],
                x_min: &[-NONE, -0.4],
                x_max: &[NONE, 0.4],
                soft: true,
                last_stage: 15,
                ..NO_EXTRAS
            },
        ),
        (
            "OutputDi",
            Spec {
                a: &OutputDi::A,
                b: &OutputDi::B,
                c: &OutputDi::C,
                n: 2,
                m: 1,
                horizon: 12,
                u_min: &[-2.0],
                u_max: &[2.0],
                y_min: &[-1.0],
                y_max: &[1.2],
                last_stage: 11,
                ..NO_EXTRAS
            },
        ),
        (
            "EqDi",
            Spec {
                a: &EqDi::A,
                b: &EqDi::B,
                n: 2,
                m: 1,
                horizon: 25,
                u_min: U1,
                u_max: U1X,
                last_stage: 25,
                terminal_equality: true,
                ..NO_EXTRAS
            },
        ),
        (
            "AftiPre",
            Spec {
                a: &AftiPre::A,
                b: &AftiPre::B,
                n: 4,
                m: 2,
                horizon: 10,
                u_min: &[-25.0, -25.0],
                u_max: &[25.0, 25.0],
                x_min: &[-NONE, -0.5, -NONE, -NONE],
                x_max: &[NONE, 0.5, NONE, NONE],
                last_stage: 10,
                prestab: Some((&[1e-6, 10.000001, 1e-6, 10.000001], &[0.01, 0.01])),
                ..NO_EXTRAS
            },
        ),
        (
            "OffsetFreeDi",
            Spec {
                a: &OffsetFreeDi::A,
                b: &OffsetFreeDi::B,
                c: &OffsetFreeDi::C,
                n: 2,
                m: 1,
                horizon: 15,
                u_min: &[-5.0],
                u_max: &[5.0],
                du: &[-1.0, 1.0],
                y_min: &[-1.5],
                y_max: &[1.5],
                soft: true,
                last_stage: 15,
                ..NO_EXTRAS
            },
        ),
        (
            "TwoMasses",
            Spec {
                a: &TwoMasses::A,
                b: &TwoMasses::B,
                n: 4,
                m: 2,
                horizon: 10,
                u_min: &[-1.0, -1.0],
                u_max: &[1.0, 1.0],
                du: &[-0.4, 0.4, -0.4, 0.4],
                x_min: &[-2.0, -1.0, -2.0, -1.0],
                x_max: &[2.0, 1.0, 2.0, 1.0],
                last_stage: 10,
                ..NO_EXTRAS
            },
        ),
    ]
}

/// A fresh controller of the named kind, in f64 or f32.
fn controller(name: &str, f32: bool) -> Box<dyn Ctl> {
    macro_rules! pick {
        ($($n:literal => $c:ident),*) => {
            match name {
                $($n => if f32 {
                    Box::new($c::<f32>::default())
                } else {
                    Box::new($c::<f64>::default())
                },)*
                _ => unreachable!(),
            }
        };
    }
    pick!(
        "RateDi" => RateDiMpc, "StateDi" => StateDiMpc, "SoftRateDi" => SoftRateDiMpc,
        "OutputDi" => OutputDiMpc, "EqDi" => EqDiMpc, "AftiPre" => AftiPreMpc,
        "OffsetFreeDi" => OffsetFreeDiMpc, "TwoMasses" => TwoMassesMpc
    )
}

/// Initial-state scale of each problem (the plant's kicks are of the same size).
fn x_scale(name: &str) -> Vec<f64> {
    match name {
        "AftiPre" => vec![5.0, 0.4, 2.0, 20.0],
        "TwoMasses" => vec![1.5, 0.8, 1.5, 0.8],
        "OffsetFreeDi" | "OutputDi" => vec![1.0, 0.5],
        _ => vec![4.0, 0.45],
    }
}

fn run_all(loops: u64, steps: usize) {
    for (name, spec) in specs() {
        // `ONLY=<name>` runs one spec.
        if std::env::var("ONLY").is_ok_and(|o| o != name) {
            continue;
        }
        for f32 in [false, true] {
            let rel = if f32 { 1e-5 } else { 1e-9 };
            let mut total = Tally::default();
            for l in 0..loops {
                let mut c = controller(name, f32);
                let seed = 0x5eed_0000 + 7919 * l + u64::from(f32);
                let t = closed_loop(c.as_mut(), &spec, &x_scale(name), rel, seed, steps, name);
                total.steps += t.steps;
                total.solved += t.solved;
                total.constrained += t.constrained;
                total.restarts += t.restarts;
                total.worst = total.worst.max(t.worst);
            }
            eprintln!("{name} f32={f32}: {total:?}");
            // The loops exercise the solver: most steps solved, many of them constrained.
            assert!(total.solved * 2 > total.steps, "{name}: {total:?}");
            assert!(total.constrained * 20 > total.solved, "{name}: {total:?}");
        }
    }
}

#[test]
fn every_solved_step_meets_every_declared_constraint() {
    run_all(6, 150);
}

/// The loop of the long run where a Solved f32 step had a soft state row over its bound by 1.8×
/// the tolerance with no slack reported: the least-distance step had left the slack's active
/// bound (s ≥ 0) ~3e-5 off 0, and putting it on 0 moved the row. Now such a move is followed by
/// a direct check of every row (failing: the Goldfarb–Idnani fallback).
#[test]
fn f32_soft_slack_put_on_its_bound_keeps_the_rows() {
    let (_, spec) = specs()
        .into_iter()
        .find(|(n, _)| *n == "SoftRateDi")
        .expect("spec");
    let mut c = controller("SoftRateDi", true);
    let t = closed_loop(
        c.as_mut(),
        &spec,
        &x_scale("SoftRateDi"),
        1e-5,
        1_592_986_287,
        240,
        "SoftRateDi",
    );
    assert_eq!(t.solved, 240);
}

/// The long run (`cargo test --test mpc_solved_feasible -- --ignored`).
#[test]
#[ignore]
fn every_solved_step_meets_every_declared_constraint_long() {
    run_all(200, 300);
}

/// The case of the issue: the second step, warm-started from the first one's active set, gave
/// U = [0, −0.2, −0.3805, …] with |Δu| 1.7e-2 beyond its bound 0.2; the cold start gives
/// [0, −0.2, −0.3724, …].
#[test]
fn the_issue_case_warm_equals_cold() {
    let mut warm = RateDiMpc::new();
    warm.step(&[-4.0, -3.0]).unwrap();
    let s = warm.step(&[0.6, -0.4]).unwrap();
    assert_eq!(s.status, MpcStatus::Solved);
    let mut cold = RateDiMpc::new();
    cold.step(&[-4.0, -3.0]).unwrap();
    cold.settings_mut().warm_start = false;
    let c = cold.step(&[0.6, -0.4]).unwrap();
    assert_eq!(c.status, MpcStatus::Solved);
    let (uw, uc) = (warm.u_seq(), cold.u_seq());
    for k in 0..6 {
        assert!((uw[k] - uc[k]).abs() <= 1e-9, "warm {uw:?} cold {uc:?}");
    }
    let mut prev = 0.0; // u(−1): the first step's u(0)
    let mut first = RateDiMpc::new();
    if let Ok(s) = first.step(&[-4.0, -3.0]) {
        prev = s.u[0];
    }
    for k in 0..6 {
        let du = uw[k] - if k == 0 { prev } else { uw[k - 1] };
        assert!(du.abs() <= 0.2 + 1e-9, "Δu({k}) = {du}: {uw:?}");
    }
}
