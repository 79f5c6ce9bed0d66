//! Side-by-side timing of the controller `#[mpc::linear_mpc]` emits against Clarabel (issue 6),
//! on 200-step closed loops of the benchmark problems in `tests/fixtures/mpc_benchmarks.json`.
//!
//! Run: `cargo run --release --example bench_step`
//!
//! Per problem, one line:
//! `bench problem=… n=… m=… N=… ours_us=… clarabel_us=… clarabel_sparse_us=… speedup=… max_abs_diff=…`
//! with per-step medians in µs (`n` states, `m` inputs, `N` the horizon), then one indented
//! line of details (QP sizes, the unconstrained-step comparison, statuses).
//!
//! - The problems are declared in `examples/bench_models/mod.rs` with `#[mpc::linear_mpc]`.
//! - The closed loop x(k+1) = A x + B u(0) + w(k) is driven by Clarabel at gap and feasibility
//!   tolerances 1e-12 on the emitted condensed QP (the accuracy reference), with seeded
//!   disturbances w (uniform ±0.5 on the oscillating masses' velocities, ±0.01 elsewhere); each
//!   solver is then timed on the identical sequence of states.
//! - "ours" is `controller.step(&x)` of the emitted controller: everything from the measured
//!   state to the input sequence (the fixed-size unconstrained path of `mpc::controller::fixed`
//!   and, when it cannot certify the unconstrained optimum, the parameter vector, F, v, the
//!   warm-started dual active-set solve, the projection of U), along the sequence.
//! - "clarabel" is Clarabel at its default tolerances on the identical condensed QP (the
//!   emitted H, W, F_p, v_p), set up once, then only q and b updated per step, presolve off,
//!   solve time only (q and b are formed outside the timed region). "clarabel_sparse" is the
//!   same on the uncondensed formulation (u and x as variables, dynamics as equalities), as a
//!   Clarabel user would pose it.
//! - `max_abs_diff` is max |U_ours − U_clarabel_tight| over all steps.
//! - `BENCH_DEBUG=1` also prints, per run of unconstrained-feasible steps, its start, length and
//!   per-step times (ours, the column-block product) to stderr.
//! - The detail line compares, on the steps where the unconstrained optimum is feasible, our
//!   step with a bare F_x·x0 product timed in the same run: the fastest of three
//!   implementations ([`BareProducts`]). Both are timed in sequence: each maximal run of
//!   consecutive unconstrained-feasible steps is replayed `REPS` times from a clone of the
//!   controller taken before it (outside the timed region), the products on the same states;
//!   per run the median, then the mean per step (`ratio` = ours / fastest product).
//! - Single-step times have the median cost of an `Instant` pair (`timer_us`) subtracted.
//! - `bench_constrained problem=… N=… steps=… ours_median_us=… ours_p90_us=… ours_max_us=…
//!   baseline_median_us=… speedup_median=… speedup_p90=… max_abs_diff=…` (issue 16): on the
//!   constrained steps of the same closed loop (the unconstrained optimum violates a row or
//!   bound), the controller's full path replayed twice per step, alternately: with our solver
//!   (v, z_unc, W z_unc from the state — v and W z_unc as the controller's screen forms them,
//!   a pair's second row from its first's product (`screen::paired`) — then the warm-started
//!   least-distance solve, which does not read F — F = F_p p + f0 is formed only when it falls
//!   back to Goldfarb–Idnani, as `controller::solve_qp` does; the workspace prepared at setup,
//!   as `controller::prepare` does at construction) and with the solver as it was before
//!   issue 16, frozen in `bench_models/baseline_qp.rs`, after F, v, z_unc, W z_unc (each row's
//!   own product: that solver has no pairs) — the same product kernel (`screen::affine`'s row
//!   loop), the same states, the same cache conditions; `max_abs_diff` = max |U − U_baseline|
//!   over both our replay and our `controller.step`. The indented line under it gives
//!   `controller.step` itself on those steps (with the screens, observer and sequence it does
//!   besides, its first steps with cold caches); the second, `hot`, both replays of each
//!   constrained step repeated from the workspaces it started from (a second pass over the
//!   loop, the median per step), with hot caches.
//! - `bench_horizon problem=oscillating_masses N=…` for N = 10, 30, 60, 100: the masses' tables
//!   built at run time (`build_plain`), the full path of both solvers timed side by side on the
//!   constrained steps of a 200-step loop, with the workspace (`work` + `iwork`) of each and
//!   the size of the tables.

#[path = "../mpc-runtime/tests/qp_support/mod.rs"]
mod qp_support;

#[path = "bench_models/mod.rs"]
mod bench_models;

#[path = "bench_models/baseline_qp.rs"]
mod baseline_qp;

use std::hint::black_box;
use std::time::Instant;

use mpc::__private::controller::{MpcData, Tables};
use mpc::__private::qp::screen;
use mpc::controller::MpcStatus;
use mpc::qp::clarabel::ClarabelQp;
use mpc::qp::{QpDims, QpInfo, QpSettings, QpSolver, QpStatus, QpStep};
use qp_support::{Benchmark, benchmarks, matvec, sparse};

const STEPS: usize = 200;
/// Replays of each run of unconstrained-feasible steps.
const REPS: usize = 30;

struct Rng(u64);
impl Rng {
    fn uni(&mut self, a: f64, b: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        a + (b - a) * ((r >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// y = M p + c, M rows×k row-major.
fn affine(m: &[f64], p: &[f64], c: &[f64], rows: usize) -> Vec<f64> {
    let k = p.len();
    (0..rows)
        .map(|i| c[i] + (0..k).map(|j| m[i * k + j] * p[j]).sum::<f64>())
        .collect()
}

/// One recorded step of the reference closed loop.
struct Rec {
    x: Vec<f64>,
    f: Vec<f64>,
    v: Vec<f64>,
    u_tight: Vec<f64>,
    solved: bool,
    /// Whether the unconstrained optimum K_p p + k0 meets every row and bound.
    unconstrained: bool,
}

/// `MpcData` with its parts flattened to slices (empty: absent), as the bench reads them.
struct Flat<'a> {
    nx: usize,
    nu: usize,
    horizon: usize,
    np: usize,
    dims: mpc::__private::qp::QpDims,
    layout: mpc::__private::controller::Layout,
    linv: &'a [f64],
    f_p: &'a [f64],
    f0: &'a [f64],
    k_p: &'a [f64],
    k0: &'a [f64],
    w: &'a [f64],
    wk_p: &'a [f64],
    wk0: &'a [f64],
    v_p: &'a [f64],
    v0: &'a [f64],
    g: &'a [f64],
    lb: &'a [f64],
    ub: &'a [f64],
    u_min: &'a [f64],
    u_max: &'a [f64],
}

impl<'a> Flat<'a> {
    fn new(d: MpcData<'a, f64>) -> Self {
        let ineq = d.ineq;
        let rows = |f: fn(&mpc::__private::controller::Inequality<'a, f64>) -> &'a [f64]| {
            ineq.as_ref().map_or(&[][..], f)
        };
        Flat {
            nx: d.nx,
            nu: d.nu,
            horizon: d.horizon,
            np: d.np,
            dims: d.dims,
            layout: d.layout,
            linv: d.cost.linv,
            f_p: d.cost.f_p,
            f0: d.cost.f0.unwrap_or(&[]),
            k_p: d.cost.k_p,
            k0: d.cost.k0.unwrap_or(&[]),
            w: rows(|r| r.w),
            wk_p: rows(|r| r.wk_p),
            wk0: rows(|r| r.wk0),
            v_p: rows(|r| r.v_p),
            v0: rows(|r| r.v0),
            g: d.eq.map_or(&[][..], |e| e.g),
            lb: d.bounds.map_or(&[][..], |b| b.lb),
            ub: d.bounds.map_or(&[][..], |b| b.ub),
            u_min: d.limits.u_min,
            u_max: d.limits.u_max,
        }
    }
}

/// The emitted tables of a problem, as plain slices (what the bench needs besides `step`).
struct Emitted<'a> {
    data: Flat<'a>,
    h: &'a [f64],
    a: &'a [f64],
    b: &'a [f64],
    x_ref: &'a [f64],
}

/// Parameter vector p = [x0; x_r; u_r = 0] (segments as the layout says).
fn param(d: &Flat<'_>, x: &[f64], x_ref: &[f64]) -> Vec<f64> {
    let mut p = vec![0.0; d.np];
    p[..d.nx].copy_from_slice(x);
    if let Some(o) = d.layout.x_ref {
        p[o..o + d.nx].copy_from_slice(x_ref);
    }
    p
}

/// The reference closed loop, driven by Clarabel at tolerances 1e-12 on the emitted QP.
fn reference_loop(e: &Emitted<'_>, x0: &[f64], masses: bool, seed: u64) -> Vec<Rec> {
    let d = &e.data;
    let (n, m, nz, m_in) = (d.nx, d.nu, d.dims.n, d.dims.m_in);
    let dims = d.dims;
    let mut rng = Rng(seed);
    let mut x = x0.to_vec();
    let p0 = param(d, &x, e.x_ref);
    let f0 = affine(d.f_p, &p0, d.f0, nz);
    let v0 = affine(d.v_p, &p0, d.v0, m_in);
    let step0 = QpStep::new(&f0).ineq(&v0).bounds(d.lb, d.ub);
    let mut tight =
        ClarabelQp::new(dims, e.h, d.g, d.w, &step0, QpSettings::clarabel_tight()).unwrap();
    let mut z = vec![0.0; nz];
    let mut out = Vec::with_capacity(STEPS);
    for _ in 0..STEPS {
        let p = param(d, &x, e.x_ref);
        let f = affine(d.f_p, &p, d.f0, nz);
        let v = affine(d.v_p, &p, d.v0, m_in);
        let info = tight
            .solve(&QpStep::new(&f).ineq(&v).bounds(d.lb, d.ub), &mut z)
            .unwrap();
        let solved = info.status == QpStatus::Solved;
        let zu = affine(d.k_p, &p, d.k0, nz);
        let wz = matvec(d.w, &zu, m_in, nz);
        let unconstrained = wz.iter().zip(&v).all(|(a, b)| *a <= *b)
            && zu
                .iter()
                .zip(d.lb.iter().zip(d.ub))
                .all(|(z, (l, u))| *l <= *z && *z <= *u);
        let u: Vec<f64> = if solved {
            z[..m].to_vec()
        } else {
            vec![0.0; m]
        };
        let mut xn = matvec(e.a, &x, n, n);
        for (xi, bi) in xn.iter_mut().zip(matvec(e.b, &u, n, m)) {
            *xi += bi;
        }
        for (i, xi) in xn.iter_mut().enumerate() {
            let amp = if masses {
                if i >= n / 2 { 0.5 } else { 0.0 }
            } else {
                0.01
            };
            if amp > 0.0 {
                *xi += rng.uni(-amp, amp);
            }
        }
        out.push(Rec {
            x: x.clone(),
            f,
            v,
            u_tight: z.clone(),
            solved,
            unconstrained,
        });
        x = xn;
    }
    out
}

/// The bare F_x·x0 product three ways, each at its best: row by row with the runtime's
/// four-accumulator dot (`mpc::qp::screen::affine`, its row loop compiled for the width), as
/// a nalgebra static-size matrix–vector product, and by columns in register blocks of eight rows with the sizes as const generics
/// (the loop structure of `mpc::controller::fixed`, without its offset and tests).
struct BareProducts<const R: usize, const K: usize> {
    rows: Vec<f64>,
    na: nalgebra::SMatrix<f64, R, K>,
    cols: Box<[[f64; R]; K]>,
}

impl<const R: usize, const K: usize> BareProducts<R, K> {
    fn new(f_x: &[f64]) -> Self {
        BareProducts {
            rows: f_x.to_vec(),
            na: nalgebra::SMatrix::<f64, R, K>::from_row_slice(f_x),
            cols: Box::new(core::array::from_fn(|j| {
                core::array::from_fn(|i| f_x[i * K + j])
            })),
        }
    }

    /// Seconds for the products at the states `xs` in turn, for each of the three ways.
    fn time(&self, xs: &[&[f64]]) -> [f64; 3] {
        let mut y = [0.0; R];
        let t0 = Instant::now();
        for x in xs {
            screen::affine(&self.rows, black_box(x), &[], R, K, &mut y);
            black_box(&y);
        }
        let rows = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        for x in xs {
            let xv = nalgebra::SVector::<f64, K>::from_column_slice(black_box(x));
            black_box(self.na * xv);
        }
        let na = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        for x in xs {
            let x: &[f64; K] = (*x).try_into().unwrap();
            column_blocks(&self.cols, black_box(x), &mut y);
            black_box(&y);
        }
        let cols = t0.elapsed().as_secs_f64();
        [rows, na, cols]
    }
}

/// Median cost of one `Instant::now()` + `elapsed()` pair, subtracted from every timed region.
fn timer_overhead() -> f64 {
    let mut t: Vec<f64> = (0..20_000)
        .map(|_| {
            let t0 = Instant::now();
            black_box(t0.elapsed().as_secs_f64())
        })
        .collect();
    median(&mut t)
}

/// y = F x with F given by columns, rows in register blocks of eight.
#[inline(never)]
fn column_blocks<const R: usize, const K: usize>(
    f: &[[f64; R]; K],
    x: &[f64; K],
    y: &mut [f64; R],
) {
    const B: usize = 8;
    let full = R / B * B;
    let mut b = 0;
    while b < full {
        let mut acc = [0.0; B];
        for (col, xj) in f.iter().zip(x) {
            for (a, v) in acc.iter_mut().zip(&col[b..b + B]) {
                *a += *v * *xj;
            }
        }
        y[b..b + B].copy_from_slice(&acc);
        b += B;
    }
    for i in full..R {
        let mut s = 0.0;
        for (col, xj) in f.iter().zip(x) {
            s += col[i] * *xj;
        }
        y[i] = s;
    }
}

/// Times one problem. `$plant` is the declared struct, `$ctrl` its emitted controller.
macro_rules! bench {
    ($plant:ident, $ctrl:ident, $name:expr, $bm:expr) => {
        if selected(stringify!($plant)) {
            bench!(@run bench_models::$plant, bench_models::$ctrl<f64>, bench_models::$ctrl<f32>, $name, $bm)
        }
    };
    (@run $plant:ty, $ctrl:ty, $ctrl32:ty, $name:expr, $bm:expr) => {{
        type P = $plant;
        let bm: &Benchmark = $bm;
        let bare = BareProducts::<{ P::N_VAR }, { P::NX }>::new(&P::F_X);
        let e = Emitted {
            data: Flat::new(<P as Tables<f64>>::DATA),
            h: &P::H,
            a: &P::A,
            b: &P::B,
            x_ref: &bm.x_r,
        };
        let (traj, u_ours) = run(
            &e,
            $name,
            bm,
            || <$ctrl>::new(),
            |c: &mut $ctrl, x: &[f64]| {
                let x: &[f64; P::NX] = x.try_into().unwrap();
                let s = c.step(x).expect("finite state");
                (s.status, c.u_seq().to_vec())
            },
            // The same call for the batched timing, without copying U to the heap.
            |c: &mut $ctrl, x: &[f64]| {
                let x: &[f64; P::NX] = x.try_into().unwrap();
                black_box(c.step(x).expect("finite state"));
            },
            |xs: &[&[f64]]| bare.time(xs),
        );
        let mut c32 = Box::new(<$ctrl32>::default());
        f32_line($name, P::NU, &traj, &u_ours, |x: &[f64]| {
            let x: [f32; P::NX] = core::array::from_fn(|i| x[i] as f32);
            let s = c32.step(&x).expect("finite state");
            let u = c32.u_seq().iter().map(|v| f64::from(*v)).collect();
            (s.status, u)
        });
    }};
}

fn run<C: Clone>(
    e: &Emitted<'_>,
    name: &str,
    bm: &Benchmark,
    new: impl Fn() -> C,
    step: impl Fn(&mut C, &[f64]) -> (MpcStatus, Vec<f64>),
    step_only: impl Fn(&mut C, &[f64]),
    bare: impl Fn(&[&[f64]]) -> [f64; 3],
) -> (Vec<Rec>, Vec<Vec<f64>>) {
    let d = &e.data;
    let (n, m, horizon, nz, m_in) = (d.nx, d.nu, d.horizon, d.dims.n, d.dims.m_in);
    let traj = reference_loop(
        e,
        &bm.first_step.0,
        name == "oscillating_masses",
        0x5EED_0000 + horizon as u64,
    );
    let n_unc = traj.iter().filter(|r| r.unconstrained).count();

    let timer = timer_overhead();
    // Ours: the emitted controller along the sequence; the first step of each closed loop
    // from a fresh controller. Before each maximal run of consecutive unconstrained-feasible
    // steps, the controller is cloned for the replays below.
    let mut ctrl = Box::new(new());
    let mut t_ours = Vec::with_capacity(STEPS);
    let mut u_ours: Vec<Vec<f64>> = Vec::with_capacity(STEPS);
    let mut runs: Vec<(usize, usize, Box<C>)> = Vec::new();
    let mut max_diff: f64 = 0.0;
    let mut not_solved = 0;
    let (mut unref_solved, mut unref_diff) = (0, 0.0f64);
    for (k, r) in traj.iter().enumerate() {
        if r.unconstrained {
            match runs.last_mut() {
                Some((start, len, _)) if *start + *len == k => *len += 1,
                _ => runs.push((k, 1, ctrl.clone())),
            }
        }
        let t0 = Instant::now();
        let (status, u) = step(&mut ctrl, black_box(&r.x));
        t_ours.push((t0.elapsed().as_secs_f64() - timer).max(0.0) * 1e6);
        u_ours.push(u[..horizon * m].to_vec());
        if r.solved {
            if status == MpcStatus::Solved {
                let dd = u
                    .iter()
                    .zip(&r.u_tight)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                max_diff = max_diff.max(dd);
            } else {
                not_solved += 1;
            }
        } else {
            // Clarabel did not report solved: compare with its last iterate anyway.
            if status == MpcStatus::Solved {
                unref_solved += 1;
            }
            let dd = u
                .iter()
                .zip(&r.u_tight)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            unref_diff = unref_diff.max(dd);
        }
    }

    // The unconstrained-feasible steps in their sequence: each run replayed REPS times from
    // its clone (cloned outside the timed region), timed as a whole; the bare products timed
    // on the same states in the same way. Per run the median over the replays, then the
    // mean per step over all runs (weighted by their lengths).
    let (mut sum_ours, mut sum_mv, mut count) = (0.0, [0.0; 3], 0usize);
    for (start, len, c0) in &runs {
        let xs: Vec<&[f64]> = traj[*start..start + len]
            .iter()
            .map(|r| r.x.as_slice())
            .collect();
        let mut t = Vec::with_capacity(REPS);
        let mut t_mv: [Vec<f64>; 3] = Default::default();
        for _ in 0..REPS {
            let mut c = c0.clone();
            let t0 = Instant::now();
            for x in &xs {
                step_only(&mut c, black_box(x));
            }
            t.push(t0.elapsed().as_secs_f64() - timer);
            for (tv, v) in t_mv.iter_mut().zip(bare(&xs)) {
                tv.push(v - timer);
            }
        }
        if std::env::var("BENCH_DEBUG").is_ok() {
            let mut tt = t.clone();
            let mut tb = t_mv[2].clone();
            eprintln!(
                "run start {start} len {len} ours {:.3} us cols {:.3} us",
                median(&mut tt) * 1e6 / *len as f64,
                median(&mut tb) * 1e6 / *len as f64
            );
        }
        sum_ours += median(&mut t);
        for (s, tv) in sum_mv.iter_mut().zip(t_mv.iter_mut()) {
            *s += median(tv);
        }
        count += len;
    }
    let per = |s: f64| s / count.max(1) as f64 * 1e6;

    constrained_line(e, name, &traj, &t_ours, &u_ours, timer);

    let (mut t_cl, mut t_cs) = clarabel_times(e, bm, &traj);

    let ref_not_solved = traj.iter().filter(|r| !r.solved).count();
    let (ours, cla, spa, unc) = (
        median(&mut t_ours),
        median(&mut t_cl),
        median(&mut t_cs),
        per(sum_ours),
    );
    let [mv_rows, mv_na, mv_cols] = sum_mv.map(per);
    // The fastest of the three is the reference.
    let mv = mv_rows.min(mv_na).min(mv_cols);
    println!(
        "bench problem={name} n={n} m={m} N={horizon} ours_us={ours:.2} clarabel_us={cla:.1} clarabel_sparse_us={spa:.1} speedup={:.1} max_abs_diff={max_diff:.2e}",
        cla / ours
    );
    println!(
        "      qp_variables={nz} qp_rows={m_in} unconstrained_steps={n_unc}/{STEPS} ours_unc_us={unc:.4} fx_x0_us={mv:.4} (rows {mv_rows:.4}, nalgebra {mv_na:.4}, columns {mv_cols:.4}) ratio={:.2} unconstrained_runs={} timer_us={:.4} reference_not_solved={ref_not_solved} (ours solved {unref_solved}, max diff to its iterate {unref_diff:.1e}) ours_not_solved={not_solved}",
        unc / mv,
        runs.len(),
        timer * 1e6,
    );
    (traj, u_ours)
}

/// The same declaration compiled for f32 (tables cast at compile time), stepped on the f64
/// loop's states: the largest difference of its applied input u(0) and of its whole sequence U
/// from the f64 controller's (absolute, and relative to the largest |u| of the loop), and its
/// step time on the constrained steps.
fn f32_line(
    name: &str,
    nu: usize,
    traj: &[Rec],
    u_ours: &[Vec<f64>],
    mut step32: impl FnMut(&[f64]) -> (MpcStatus, Vec<f64>),
) {
    let timer = timer_overhead();
    let (mut worst, mut worst_first, mut u_scale) = (0.0f64, 0.0f64, 0.0f64);
    let (mut not_solved, mut t) = (0, Vec::new());
    for (r, u64s) in traj.iter().zip(u_ours) {
        let t0 = Instant::now();
        let (status, u) = step32(black_box(&r.x));
        if !r.unconstrained {
            t.push((t0.elapsed().as_secs_f64() - timer).max(0.0) * 1e6);
        }
        if status != MpcStatus::Solved {
            not_solved += 1;
        }
        for (i, (a, b)) in u.iter().zip(u64s).enumerate() {
            worst = worst.max((a - b).abs());
            if i < nu {
                worst_first = worst_first.max((a - b).abs());
            }
            u_scale = u_scale.max(b.abs());
        }
    }
    println!(
        "      f32 problem={name}: max_abs_diff_u0={worst_first:.2e} max_abs_diff_U={worst:.2e} relative_U={:.2e} (vs f64, every step, same states; max |u| = {u_scale:.3}) not_solved={not_solved} constrained_median_us={:.2}",
        worst / u_scale.max(1.0),
        quantile(&t, 0.5)
    );
}

/// Clarabel at defaults along the same sequence: on the identical condensed QP (set up once,
/// updated per step) and on the sparse formulation; the solve times in µs.
fn clarabel_times(e: &Emitted<'_>, bm: &Benchmark, traj: &[Rec]) -> (Vec<f64>, Vec<f64>) {
    let d = &e.data;
    let (horizon, nz) = (d.horizon, d.dims.n);
    // Clarabel at defaults on the same condensed QP, set up once, updated per step.
    let dims = d.dims;
    let step0 = QpStep::new(&traj[0].f).ineq(&traj[0].v).bounds(d.lb, d.ub);
    let mut cl = ClarabelQp::new(dims, e.h, d.g, d.w, &step0, QpSettings::clarabel()).unwrap();
    let mut z = vec![0.0; nz];
    let mut t_cl = Vec::with_capacity(STEPS);
    for r in traj {
        let s = QpStep::new(&r.f).ineq(&r.v).bounds(d.lb, d.ub);
        let t0 = Instant::now();
        cl.solve(&s, &mut z).unwrap();
        t_cl.push(t0.elapsed().as_secs_f64() * 1e6);
    }

    // Clarabel at defaults on the sparse formulation.
    let sp = sparse(bm, horizon);
    let sdims = QpDims {
        n: sp.n,
        m_eq: sp.m_eq,
        m_in: 0,
        bounds: true,
    };
    let q0 = sp.q(&traj[0].x);
    let sstep0 = QpStep::new(&sp.f).eq(&q0).bounds(&sp.lb, &sp.ub);
    let mut cs =
        ClarabelQp::new(sdims, &sp.h, &sp.g, &[], &sstep0, QpSettings::clarabel()).unwrap();
    let mut zs = vec![0.0; sp.n];
    let mut t_cs = Vec::with_capacity(STEPS);
    for r in traj {
        let q = sp.q(&r.x);
        let s = QpStep::new(&sp.f).eq(&q).bounds(&sp.lb, &sp.ub);
        let t0 = Instant::now();
        cs.solve(&s, &mut zs).unwrap();
        t_cs.push(t0.elapsed().as_secs_f64() * 1e6);
    }

    (t_cl, t_cs)
}

/// Quantile q of the sorted copy of `v` (NaN when empty).
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut v = v.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The parameter tables of the rows: V_p, v0, W K_p, W k0 (rows of np entries).
type RowTables<'t> = (&'t [f64], &'t [f64], &'t [f64], &'t [f64]);

/// Marks in our solver's prepared workspace whether its row pairs extend to the parameter
/// tables, as the controller's `prepare` does (then a pair's second row is formed from the
/// first's products, [`ours_rows`]).
fn ours_pairs(iwo: &mut [usize], dims: QpDims, (v_p, _, wk_p, wk0): RowTables<'_>, np: usize) {
    let tab = mpc::qp::dense::DenseSolver::<f64>::row_table(iwo, dims);
    let extend = tab.is_some_and(|t| screen::pairs_extend(t, &[v_p, wk_p], wk0, np));
    mpc::qp::dense::DenseSolver::<f64>::set_parameter_pairs(iwo, dims, extend);
}

/// v and W z_unc as the controller's step forms them (`controller::solve_qp`, the screen's
/// `certify_into`): a pair's second row from the first's product when the pairs extend to
/// the parameter tables ([`ours_pairs`]), else every row's own product.
fn ours_rows(
    (v_p, v0, wk_p, wk0): RowTables<'_>,
    (dims, np): (QpDims, usize),
    p: &[f64],
    iwo: &[usize],
    (v, wz): (&mut [f64], &mut [f64]),
) {
    match mpc::qp::dense::DenseSolver::<f64>::parameter_pairs(iwo, dims) {
        Some(tab) => {
            screen::paired(v_p, np, p, v0, dims.m_in, tab, v);
            screen::paired(wk_p, np, p, wk0, dims.m_in, tab, wz);
        }
        None => {
            screen::affine(v_p, p, v0, dims.m_in, np, v);
            screen::affine(wk_p, p, wk0, dims.m_in, np, wz);
        }
    }
}

/// Our solve as the controller's step runs it (`controller::solve_qp`): the least-distance
/// attempt, which does not read F; F filled (`fill`) and Goldfarb–Idnani only when it leaves
/// the QP undecided.
#[allow(clippy::too_many_arguments)]
fn ours_solve(
    mut s: mpc::qp::dense::DenseSolver<'_, f64>,
    fill: impl FnOnce(&mut [f64]),
    f: &mut [f64],
    v: &[f64],
    (lb, ub): (&[f64], &[f64]),
    zu: &[f64],
    wz: &[f64],
    z: &mut [f64],
) -> mpc::qp::QpInfo {
    let st = QpStep::new(&[]).ineq(v).bounds(lb, ub);
    if let Some(info) = s.try_least_distance(&st, zu, wz, z).unwrap() {
        return info;
    }
    fill(f);
    let st = QpStep::new(f).ineq(v).bounds(lb, ub);
    s.finish_from_unconstrained_rows(&st, zu, wz, z).unwrap()
}

/// Both solvers' workspaces and buffers along one closed loop, each replay's timed region as
/// one method (so the loop's replay and the hot replays run the same code).
struct Replay<'e> {
    d: &'e Flat<'e>,
    settings: QpSettings<f64>,
    rows: RowTables<'e>,
    /// The baseline's workspace.
    work: Vec<f64>,
    iwork: Vec<usize>,
    /// Ours, prepared at setup as the controller's (`controller::prepare`).
    wo: Vec<f64>,
    iwo: Vec<usize>,
    f: Vec<f64>,
    v: Vec<f64>,
    zu: Vec<f64>,
    wz: Vec<f64>,
    z: Vec<f64>,
    zo: Vec<f64>,
}

impl<'e> Replay<'e> {
    fn new(d: &'e Flat<'e>) -> Self {
        let (dims, nz, np) = (d.dims, d.dims.n, d.np);
        let settings = QpSettings::<f64>::dense();
        let rows = (d.v_p, d.v0, d.wk_p, d.wk0);
        let mut wo = vec![0.0; mpc::qp::dense::work_len(dims)];
        let mut iwo = vec![0usize; mpc::qp::dense::iwork_len(dims)];
        {
            let qp = mpc::qp::dense::DenseQp::from_validated(dims, d.linv, d.g, d.w);
            mpc::qp::dense::DenseSolver::new(qp, &mut wo, &mut iwo, settings)
                .unwrap()
                .prepare();
            ours_pairs(&mut iwo, dims, rows, np);
        }
        Replay {
            d,
            settings,
            rows,
            work: vec![0.0; baseline_qp::work_len(dims)],
            iwork: vec![0usize; baseline_qp::iwork_len(dims)],
            wo,
            iwo,
            f: vec![0.0; nz],
            v: vec![0.0; dims.m_in],
            zu: vec![0.0; nz],
            wz: vec![0.0; dims.m_in],
            z: vec![0.0; nz],
            zo: vec![0.0; nz],
        }
    }

    /// An unconstrained step: both active sets cleared, as the controller's shortcut does.
    fn clear(&mut self) {
        baseline_qp::DenseSolver::<f64>::clear_active_set(&mut self.iwork);
        mpc::qp::dense::DenseSolver::<f64>::clear_active_set(&mut self.iwo);
    }

    /// The baseline's path: F, v, z_unc, W z_unc (each row's own product), then its solve;
    /// U in `z`. Timed as a whole (µs, the timer's cost subtracted).
    fn base(&mut self, p: &[f64], timer: f64) -> (QpInfo, f64) {
        let (d, dims, nz, np) = (self.d, self.d.dims, self.d.dims.n, self.d.np);
        let t0 = Instant::now();
        screen::affine(d.f_p, black_box(p), d.f0, nz, np, &mut self.f);
        screen::affine(d.v_p, p, d.v0, dims.m_in, np, &mut self.v);
        screen::affine(d.k_p, p, d.k0, nz, np, &mut self.zu);
        screen::affine(d.wk_p, p, d.wk0, dims.m_in, np, &mut self.wz);
        let qp = baseline_qp::DenseQp::from_validated(dims, d.linv, d.g, d.w);
        let mut s =
            baseline_qp::DenseSolver::new(qp, &mut self.work, &mut self.iwork, self.settings)
                .unwrap();
        let st = QpStep::new(&self.f).ineq(&self.v).bounds(d.lb, d.ub);
        let info = s
            .solve_from_unconstrained_rows(&st, &self.zu, &self.wz, &mut self.z)
            .unwrap();
        black_box(&self.z);
        (info, (t0.elapsed().as_secs_f64() - timer).max(0.0) * 1e6)
    }

    /// Our path: v and W z_unc as the controller's screen forms them (pairs), z_unc, the
    /// stage shift, the least-distance attempt (F only on a fallback); U in `zo`. Timed.
    fn ours(&mut self, p: &[f64], timer: f64) -> (QpInfo, f64) {
        let (d, dims, nz, np) = (self.d, self.d.dims, self.d.dims.n, self.d.np);
        let t0 = Instant::now();
        ours_rows(
            self.rows,
            (dims, np),
            black_box(p),
            &self.iwo,
            (&mut self.v, &mut self.wz),
        );
        screen::affine(d.k_p, p, d.k0, nz, np, &mut self.zu);
        // As the controller's step does (`controller::solve_qp`): F only when the
        // least-distance attempt leaves the QP to Goldfarb–Idnani.
        if nz == d.horizon * d.nu {
            mpc::qp::dense::DenseSolver::<f64>::shift_active_set(&mut self.iwo, dims, d.nu);
        }
        let qp = mpc::qp::dense::DenseQp::from_validated(dims, d.linv, d.g, d.w);
        let so = mpc::qp::dense::DenseSolver::new(qp, &mut self.wo, &mut self.iwo, self.settings)
            .unwrap();
        let fill = |f: &mut [f64]| screen::affine(d.f_p, p, d.f0, nz, np, f);
        let (lb, ub) = (d.lb, d.ub);
        let (v, zu, wz) = (&self.v, &self.zu, &self.wz);
        let info = ours_solve(so, fill, &mut self.f, v, (lb, ub), zu, wz, &mut self.zo);
        black_box(&self.zo);
        (info, (t0.elapsed().as_secs_f64() - timer).max(0.0) * 1e6)
    }

    /// The step run once (advancing both workspaces as the loop's replay does), then replayed
    /// [`HOT_REPEATS`] times from the workspaces it started from, alternately baseline and
    /// ours; the median time of each; the workspaces left as after the step.
    fn hot(&mut self, p: &[f64], timer: f64) -> (f64, f64) {
        let saved = self.saved();
        self.base(p, timer);
        self.ours(p, timer);
        let after = self.saved();
        let (mut tb, mut to) = (Vec::new(), Vec::new());
        for _ in 0..HOT_REPEATS {
            self.work.copy_from_slice(&saved.0);
            self.iwork.copy_from_slice(&saved.1);
            tb.push(self.base(p, timer).1);
            self.wo.copy_from_slice(&saved.2);
            self.iwo.copy_from_slice(&saved.3);
            to.push(self.ours(p, timer).1);
        }
        (self.work, self.iwork, self.wo, self.iwo) = after;
        (median(&mut tb), median(&mut to))
    }

    /// Copies of both solvers' workspaces (what a step starts from).
    fn saved(&self) -> Saved {
        (
            self.work.clone(),
            self.iwork.clone(),
            self.wo.clone(),
            self.iwo.clone(),
        )
    }
}

/// The hot replays of the constrained steps ([`Replay::hot`]), in a second pass over the same
/// loop after the timed one (so the timed replays run in the loop's own cache conditions):
/// per step the baseline's and our median.
fn hot_pass(e: &Emitted<'_>, traj: &[Rec], timer: f64) -> (Vec<f64>, Vec<f64>) {
    let mut r = Replay::new(&e.data);
    let (mut hot_b, mut hot_o) = (Vec::new(), Vec::new());
    for rec in traj {
        if rec.unconstrained {
            r.clear();
            continue;
        }
        let (hb, ho) = r.hot(&param(&e.data, &rec.x, e.x_ref), timer);
        hot_b.push(hb);
        hot_o.push(ho);
    }
    (hot_b, hot_o)
}

/// The workspaces of both solvers (baseline's work, iwork; ours), as saved before a step.
type Saved = (Vec<f64>, Vec<usize>, Vec<f64>, Vec<usize>);

/// Replays per constrained step for the hot line of `bench_constrained`.
const HOT_REPEATS: usize = 15;

/// The `bench_constrained` line: on the constrained steps of the closed loop (the unconstrained
/// optimum violates some row or bound), the controller's full path replayed with our solver
/// against the same replay with the frozen baseline solver (`baseline_qp`): the products each
/// needs (ours v, z_unc, W z_unc — pairs as the controller forms them, [`ours_rows`] — and F
/// only on a fallback; the baseline F as well, each row's own product), then the
/// warm-started solve from z_unc, timed together ([`Replay`]);
/// our controller's own step (`t_ours`, U in `u_ours`) on the detail line; each step replayed
/// [`HOT_REPEATS`] times from the workspaces it started from, in a second pass ([`hot_pass`]:
/// hot caches, the median per step), on the `hot` line. Unconstrained steps clear both
/// replays' active sets, as the controller's shortcut does, so both warm starts see the same
/// history.
fn constrained_line(
    e: &Emitted<'_>,
    name: &str,
    traj: &[Rec],
    t_ours: &[f64],
    u_ours: &[Vec<f64>],
    timer: f64,
) {
    let d = &e.data;
    let num = d.horizon * d.nu;
    let mut r = Replay::new(d);
    let (mut t_ours_c, mut t_base, mut t_path) = (Vec::new(), Vec::new(), Vec::new());
    let mut max_diff: f64 = 0.0;
    let mut base_not_solved = 0;
    for (k, rec) in traj.iter().enumerate() {
        if rec.unconstrained {
            r.clear();
            continue;
        }
        let p = param(d, &rec.x, e.x_ref);
        let (info, tb) = r.base(&p, timer);
        t_base.push(tb);
        t_ours_c.push(t_ours[k]);
        let (info_o, to) = r.ours(&p, timer);
        t_path.push(to);
        if std::env::var("BENCH_DEBUG").is_ok() {
            eprintln!(
                "constrained step {k}: ours {to:.2} us ({} iterations, {} active), baseline {tb:.2} us ({} iterations)",
                info_o.iterations, info_o.active, info.iterations
            );
        }
        if info.status != QpStatus::Solved {
            base_not_solved += 1;
            continue;
        }
        for (i, ((a, b), o)) in u_ours[k].iter().zip(&r.z[..num]).zip(&r.zo).enumerate() {
            let j = i % d.nu;
            let clip = |x: f64| x.max(d.u_min[j]).min(d.u_max[j]);
            max_diff = max_diff
                .max((a - clip(*b)).abs())
                .max((clip(*o) - clip(*b)).abs());
        }
    }
    let q = |v: &[f64], f: f64| quantile(v, f);
    let (om, op, ox) = (q(&t_path, 0.5), q(&t_path, 0.9), q(&t_path, 1.0));
    let (bm, bp) = (q(&t_base, 0.5), q(&t_base, 0.9));
    println!(
        "bench_constrained problem={name} N={} steps={} ours_median_us={om:.2} ours_p90_us={op:.2} ours_max_us={ox:.2} baseline_median_us={bm:.2} speedup_median={:.2} speedup_p90={:.2} max_abs_diff={max_diff:.2e}",
        d.horizon,
        t_base.len(),
        bm / om,
        bp / op,
    );
    let (pm, pp) = (q(&t_ours_c, 0.5), q(&t_ours_c, 0.9));
    println!(
        "      our controller.step on these steps (screens, observer, sequence; first steps cold): median_us={pm:.2} p90_us={pp:.2} max_us={:.2} vs baseline path: speedup_median={:.2} speedup_p90={:.2} baseline_not_solved={base_not_solved}",
        q(&t_ours_c, 1.0),
        bm / pm,
        bp / pp,
    );
    let (hot_b, hot_o) = hot_pass(e, traj, timer);
    let (hom, hop, hbm, hbp) = (
        q(&hot_o, 0.5),
        q(&hot_o, 0.9),
        q(&hot_b, 0.5),
        q(&hot_b, 0.9),
    );
    println!(
        "      hot (each step {HOT_REPEATS}x from its saved workspaces, median per step): ours_median_us={hom:.2} ours_p90_us={hop:.2} baseline_median_us={hbm:.2} baseline_p90_us={hbp:.2} speedup_median={:.2} speedup_p90={:.2}",
        hbm / hom,
        hbp / hop,
    );
}

/// The oscillating-masses QP at horizon `nh`, built at run time by `build_plain`.
struct HorizonData {
    n: usize,
    m: usize,
    nz: usize,
    m_in: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
    linv: Vec<f64>,
    f_p: Vec<f64>,
    k_p: Vec<f64>,
    w: Vec<f64>,
    wk_p: Vec<f64>,
    v_p: Vec<f64>,
    v0: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    x0: Vec<f64>,
}

fn horizon_data(p: &serde_json::Value, nh: usize) -> HorizonData {
    use mpc::__private::controller::{
        PlainSpec, PlainTables, PlainTerminal, build_plain, plain_rows,
    };
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        let a = v.as_array().unwrap();
        if a.first().is_some_and(|r| r.is_array()) {
            a.iter()
                .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
                .collect()
        } else {
            a.iter().map(|x| x.as_f64().unwrap()).collect()
        }
    };
    let (a_c, b_c, q, r, pt) = (
        flat(&p["Ac"]),
        flat(&p["Bc"]),
        flat(&p["Q"]),
        flat(&p["R"]),
        flat(&p["P"]),
    );
    let (x_min, x_max, u_min, u_max) = (
        flat(&p["x_min"]),
        flat(&p["x_max"]),
        flat(&p["u_min"]),
        flat(&p["u_max"]),
    );
    let (n, m) = (12, 3);
    let spec = PlainSpec {
        nx: n,
        nu: m,
        horizon: nh,
        a_c: &a_c,
        b_c: &b_c,
        ts: 0.5,
        q: &q,
        r: &r,
        terminal: PlainTerminal::Given(&pt),
        c: &[],
        ny: 0,
        x_min: &x_min,
        x_max: &x_max,
        y_min: &[],
        y_max: &[],
        u_min: &u_min,
        u_max: &u_max,
    };
    let (nz, m_in) = (nh * m, plain_rows(&spec));
    let z = |len: usize| vec![0.0; len];
    let (mut a, mut b, mut pp, mut h, mut linv) =
        (z(n * n), z(n * m), z(n * n), z(nz * nz), z(nz * nz));
    let (mut f_p, mut k_p, mut w, mut wk_p) = (z(nz * n), z(nz * n), z(m_in * nz), z(m_in * n));
    let (mut v_p, mut v0, mut lb, mut ub) = (z(m_in * n), z(m_in), z(nz), z(nz));
    let mut work = z(mpc::__private::controller::plain_work_len(n, m, nh));
    let mut out = PlainTables {
        a: &mut a,
        b: &mut b,
        p: &mut pp,
        h: &mut h,
        linv: &mut linv,
        f_p: &mut f_p,
        k_p: &mut k_p,
        w: &mut w,
        wk_p: &mut wk_p,
        v_p: &mut v_p,
        v0: &mut v0,
        lb: &mut lb,
        ub: &mut ub,
    };
    build_plain(&spec, &mut out, &mut work).unwrap();
    HorizonData {
        n,
        m,
        nz,
        m_in,
        a,
        b,
        h,
        linv,
        f_p,
        k_p,
        w,
        wk_p,
        v_p,
        v0,
        lb,
        ub,
        u_min,
        u_max,
        x0: flat(&p["reference_first_step"][0]["x0"]),
    }
}

/// The objective and the worst inequality and bound violations of `z` (for `BENCH_DEBUG`).
fn objective_violation(d: &HorizonData, f: &[f64], v: &[f64], z: &[f64]) -> (f64, (f64, f64)) {
    let (nz, m_in) = (d.nz, d.m_in);
    let obj = (0..nz)
        .map(|i| z[i] * (f[i] + 0.5 * (0..nz).map(|j| d.h[i * nz + j] * z[j]).sum::<f64>()))
        .sum::<f64>();
    let wz = matvec(&d.w, z, m_in, nz);
    let r = wz
        .iter()
        .zip(v)
        .map(|(a, b)| a - b)
        .fold(f64::MIN, f64::max);
    let bb = z
        .iter()
        .zip(&d.lb)
        .zip(&d.ub)
        .map(|((z, l), u)| (l - z).max(z - u))
        .fold(f64::MIN, f64::max);
    (obj, (r, bb))
}

/// One horizon of the sweep: the masses' tables built at run time (`build_plain`, the functions
/// the compiler runs), the controller's full path ([`Replay`]: ours v, W z_unc (pairs), z_unc
/// and the warm-started solve; the baseline F as well) timed on the constrained steps of a
/// 200-step closed loop for our solver and the frozen baseline, side by side on the same
/// states.
fn horizon_point(p: &serde_json::Value, nh: usize) {
    let d = horizon_data(p, nh);
    let HorizonData {
        n,
        m,
        nz,
        m_in,
        ref a,
        ref b,
        ref linv,
        ref f_p,
        ref k_p,
        ref w,
        ref wk_p,
        ref v_p,
        ref v0,
        ref lb,
        ref ub,
        ref u_min,
        ref u_max,
        ..
    } = d;
    let z = |len: usize| vec![0.0; len];
    let dims = QpDims::new(nz).with_ineq(m_in).with_bounds();
    // The plain tables as the emitted ones (p = x: no references, no offsets), for the same
    // replays as the constrained line's ([`Replay`]).
    let layout = mpc::__private::controller::Layout {
        x_ref: None,
        u_ref: None,
        dist: None,
        u_prev: None,
    };
    let flat = Flat {
        nx: n,
        nu: m,
        horizon: nh,
        np: n,
        dims,
        layout,
        linv,
        f_p,
        f0: &[],
        k_p,
        k0: &[],
        w,
        wk_p,
        wk0: &[],
        v_p,
        v0,
        g: &[],
        lb,
        ub,
        u_min,
        u_max,
    };
    let mut r = Replay::new(&flat);
    let (mut v, mut zu, mut wz) = (z(m_in), z(nz), z(m_in));
    let mut rng = Rng(0x5EED_0000 + nh as u64);
    let mut x: Vec<f64> = d.x0.clone();
    let (mut t_o, mut t_b, mut diff) = (Vec::new(), Vec::new(), 0.0f64);
    let mut not_solved = 0;
    for _ in 0..STEPS {
        screen::affine(k_p, &x, &[], nz, n, &mut zu);
        screen::affine(wk_p, &x, &[], m_in, n, &mut wz);
        screen::affine(v_p, &x, v0, m_in, n, &mut v);
        let unc = wz.iter().zip(&v).all(|(a, b)| a <= b) && screen::within(&zu, lb, ub);
        let u0: Vec<f64> = if unc {
            r.clear();
            zu[..m].to_vec()
        } else {
            // Ours first, then the baseline (the sweep's order); the timer's cost is not
            // subtracted here.
            let (io, to) = r.ours(&x, 0.0);
            t_o.push(to);
            let (ib, tb) = r.base(&x, 0.0);
            t_b.push(tb);
            let (f, v, zo, zb) = (&r.f, &r.v, &r.zo, &r.z);
            if io.status == QpStatus::Solved && ib.status == QpStatus::Solved {
                let dd = zo
                    .iter()
                    .zip(zb)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if dd > 1e-6 && std::env::var("BENCH_DEBUG").is_ok() {
                    let (oo, vo) = objective_violation(&d, f, v, zo);
                    let (ob, vb) = objective_violation(&d, f, v, zb);
                    eprintln!(
                        "N={nh} diff {dd:e}: ours obj {:.12} viol {:?} it {} act {}; baseline obj {:.12} viol {:?} it {} act {}",
                        oo, vo, io.iterations, io.active, ob, vb, ib.iterations, ib.active
                    );
                }
                diff = diff.max(dd);
            } else {
                not_solved += 1;
            }
            if io.status == QpStatus::Solved {
                zo[..m].to_vec()
            } else {
                zu[..m]
                    .iter()
                    .zip(u_min)
                    .zip(u_max)
                    .map(|((u, l), h)| u.max(*l).min(*h))
                    .collect()
            }
        };
        let mut xn = matvec(a, &x, n, n);
        for (xi, bi) in xn.iter_mut().zip(matvec(b, &u0, n, m)) {
            *xi += bi;
        }
        for xi in xn[n / 2..].iter_mut() {
            *xi += rng.uni(-0.5, 0.5);
        }
        x = xn;
    }
    let bytes = |w: usize, iw: usize| (w * 8 + iw * 8) as f64 / 1024.0;
    let tables = (nz * nz + m_in * nz + 2 * m_in * n + 2 * nz * n + m_in + 2 * nz) * 8;
    println!(
        "bench_horizon problem=oscillating_masses N={nh} qp_variables={nz} qp_rows={m_in} steps={} ours_median_us={:.2} ours_p90_us={:.2} ours_max_us={:.2} baseline_median_us={:.2} baseline_p90_us={:.2} speedup_median={:.2} speedup_p90={:.2} ours_workspace_kib={:.1} baseline_workspace_kib={:.1} tables_kib={:.1} max_abs_diff={diff:.2e} not_solved={not_solved}",
        t_o.len(),
        quantile(&t_o, 0.5),
        quantile(&t_o, 0.9),
        quantile(&t_o, 1.0),
        quantile(&t_b, 0.5),
        quantile(&t_b, 0.9),
        quantile(&t_b, 0.5) / quantile(&t_o, 0.5),
        quantile(&t_b, 0.9) / quantile(&t_o, 0.9),
        bytes(
            mpc::qp::dense::work_len(dims),
            mpc::qp::dense::iwork_len(dims)
        ),
        bytes(baseline_qp::work_len(dims), baseline_qp::iwork_len(dims)),
        tables as f64 / 1024.0,
    );
}

/// `BENCH_ONLY=Afti16,horizon` runs only those benchmarks (the `bench!` type names, `horizon`
/// for the sweep); unset, all of them.
fn selected(what: &str) -> bool {
    std::env::var("BENCH_ONLY").map_or(true, |only| only.split(',').any(|o| o == what))
}

fn main() {
    let all = benchmarks(include_str!("../tests/fixtures/mpc_benchmarks.json"));
    let by = |name: &str| {
        all.iter()
            .find(|b| b.name == name)
            .expect("fixture problem")
    };
    bench!(
        Masses,
        MassesMpc,
        "oscillating_masses",
        by("oscillating_masses")
    );
    bench!(Quadrotor, QuadrotorMpc, "quadrotor", by("quadrotor"));
    bench!(Quadrotor20, Quadrotor20Mpc, "quadrotor", by("quadrotor"));
    bench!(Afti16, Afti16Mpc, "afti16", by("afti16"));
    bench!(
        DoubleIntegrator,
        DoubleIntegratorMpc,
        "double_integrator",
        by("double_integrator")
    );
    let fixture: serde_json::Value =
        serde_json::from_str(include_str!("../tests/fixtures/mpc_benchmarks.json")).unwrap();
    let masses = fixture
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "oscillating_masses")
        .unwrap();
    for nh in [10, 30, 60, 100] {
        if selected("horizon") {
            horizon_point(masses, nh);
        }
    }
}
