//! Seeded fuzz of the dense solver's warm start: every `Solved` answer meets every constraint
//! to the solver's feasibility tolerance (1e-9·(1 + |b|) in f64) and equals the cold-started
//! answer, warm-started from the active sets other problems on the same H, G, W left behind
//! (random active sets) and along slowly drifting sequences (as MPC steps).
//!
//! A workspace prepared at setup (`DenseSolver::prepare`) gives bit-identical answers to one
//! that computes its tables during the solves.
//!
//! Regression of issue 11, item 0: the row-skipping cache of the active-set scan kept the slack
//! a row had before it entered the active set; when the row left it again (`drop_at`) the scan
//! skipped it on that stale value and a `Solved` answer could violate it.

#![allow(clippy::needless_range_loop)]

use mpc_runtime::qp::dense::{self, DenseQp, DenseSolver};
use mpc_runtime::qp::{QpDims, QpSettings, QpSolver, QpStatus, QpStep};

/// xorshift64* — a deterministic generator so failures reproduce.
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

fn dotp(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The fixed part of a QP (H, G, W) with its factor.
struct Fixed {
    dims: QpDims,
    h: Vec<f64>,
    linv: Vec<f64>,
    g: Vec<f64>,
    w: Vec<f64>,
}

/// The per-solve data.
#[derive(Clone)]
struct Data {
    f: Vec<f64>,
    q: Vec<f64>,
    v: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

impl Data {
    fn step(&self) -> QpStep<'_, f64> {
        QpStep::new(&self.f)
            .eq(&self.q)
            .ineq(&self.v)
            .bounds(&self.lb, &self.ub)
    }
}

fn random_fixed(rng: &mut Rng, bounds_only: bool) -> Fixed {
    let n = 1 + rng.below(14);
    let m_eq = if bounds_only { 0 } else { rng.below(n / 3 + 1) };
    let m_in = if bounds_only { 0 } else { rng.below(3 * n + 1) };
    let bounds = bounds_only || rng.below(3) != 0;
    let mut m = vec![0.0; n * n];
    for x in m.iter_mut() {
        *x = rng.uni(-1.0, 1.0);
    }
    let mut h = vec![0.0; n * n];
    let reg = [1e-3, 0.1, 1.0][rng.below(3)];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| m[k * n + i] * m[k * n + j]).sum::<f64>();
        }
        h[i * n + i] += reg;
    }
    let mut linv = vec![0.0; n * n];
    dense::inverse_factor(&h, n, &mut linv).unwrap();
    let g: Vec<f64> = (0..m_eq * n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let mut w: Vec<f64> = (0..m_in * n).map(|_| rng.uni(-1.0, 1.0)).collect();
    // Some rows in opposite pairs (the two sides of a bound on a predicted state), some
    // duplicated: the degenerate shapes MPC produces.
    for i in 1..m_in {
        match rng.below(6) {
            0 => {
                for j in 0..n {
                    w[i * n + j] = -w[(i - 1) * n + j];
                }
            }
            1 => {
                for j in 0..n {
                    w[i * n + j] = w[(i - 1) * n + j];
                }
            }
            _ => {}
        }
    }
    let dims = QpDims {
        n,
        m_eq,
        m_in,
        bounds,
    };
    Fixed {
        dims,
        h,
        linv,
        g,
        w,
    }
}

/// Data feasible at a random point z_f (so the problem is feasible), with margins `width`.
fn random_data(rng: &mut Rng, p: &Fixed, scale: f64, width: f64) -> Data {
    let d = p.dims;
    let n = d.n;
    let zf: Vec<f64> = (0..n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let f = (0..n).map(|_| rng.uni(-scale, scale)).collect();
    let q = (0..d.m_eq)
        .map(|i| dotp(&p.g[i * n..(i + 1) * n], &zf))
        .collect();
    let v = (0..d.m_in)
        .map(|i| {
            if rng.below(10) == 0 {
                1e30
            } else {
                dotp(&p.w[i * n..(i + 1) * n], &zf) + rng.uni(0.0, width)
            }
        })
        .collect();
    let (mut lb, mut ub) = (Vec::new(), Vec::new());
    if d.bounds {
        for &z in &zf {
            lb.push(if rng.below(6) == 0 {
                -1e30
            } else {
                z - rng.uni(0.0, width)
            });
            ub.push(if rng.below(6) == 0 {
                1e30
            } else {
                z + rng.uni(0.0, width)
            });
        }
    }
    Data { f, q, v, lb, ub }
}

/// Largest violation of any constraint at z, each relative to 1 + |right-hand side|.
fn max_violation(p: &Fixed, dt: &Data, z: &[f64]) -> f64 {
    let n = p.dims.n;
    let mut worst = 0.0f64;
    for i in 0..p.dims.m_eq {
        let r = dotp(&p.g[i * n..(i + 1) * n], z) - dt.q[i];
        worst = worst.max(r.abs() / (1.0 + dt.q[i].abs()));
    }
    for i in 0..p.dims.m_in {
        if dt.v[i] < 1e30 {
            let r = dotp(&p.w[i * n..(i + 1) * n], z) - dt.v[i];
            worst = worst.max(r / (1.0 + dt.v[i].abs()));
        }
    }
    for j in 0..dt.lb.len() {
        if dt.lb[j] > -1e30 {
            worst = worst.max((dt.lb[j] - z[j]) / (1.0 + dt.lb[j].abs()));
        }
        if dt.ub[j] < 1e30 {
            worst = worst.max((z[j] - dt.ub[j]) / (1.0 + dt.ub[j].abs()));
        }
    }
    worst
}

fn objective(p: &Fixed, f: &[f64], z: &[f64]) -> f64 {
    let n = p.dims.n;
    let mut s = dotp(f, z);
    for i in 0..n {
        s += 0.5 * z[i] * dotp(&p.h[i * n..(i + 1) * n], z);
    }
    s
}

/// Solves `dt` on the workspaces (warm or cold as `settings` say).
fn solve(
    p: &Fixed,
    dt: &Data,
    work: &mut [f64],
    iwork: &mut [usize],
    settings: QpSettings<f64>,
) -> (Vec<f64>, QpStatus) {
    let qp = DenseQp::new(p.dims, &p.linv, &p.g, &p.w).unwrap();
    let mut s = DenseSolver::new(qp, work, iwork, settings).unwrap();
    let mut z = vec![0.0; p.dims.n];
    let info = s.solve(&dt.step(), &mut z).unwrap();
    (z, info.status)
}

/// Counts of one fuzz run.
#[derive(Default, Debug)]
struct Tally {
    solved: usize,
    warm_solved: usize,
    worst_violation: f64,
}

/// One problem: `k` solves, each warm-started from what the previous one (a random other
/// problem on the same H, G, W, or a drift of the last) left, checked against a cold start.
fn fuzz_problem(rng: &mut Rng, k: usize, bounds_only: bool, tally: &mut Tally) {
    let p = random_fixed(rng, bounds_only);
    let cold = QpSettings {
        warm_start: false,
        ..QpSettings::dense()
    };
    let mut work = vec![0.0; dense::work_len(p.dims)];
    let mut iwork = vec![0; dense::iwork_len(p.dims)];
    let (mut wc, mut iwc) = (work.clone(), iwork.clone());
    // A third workspace prepared at setup (`DenseSolver::prepare`: row tables, rows of H⁻¹,
    // cached bound columns) must solve exactly as the one that computes them on the way.
    let (mut wp, mut iwp) = (work.clone(), iwork.clone());
    {
        let qp = DenseQp::new(p.dims, &p.linv, &p.g, &p.w).unwrap();
        DenseSolver::new(qp, &mut wp, &mut iwp, QpSettings::dense())
            .unwrap()
            .prepare();
    }
    let mut dt = random_data(rng, &p, 10.0, 0.5);
    for step in 0..k {
        dt = match rng.below(3) {
            // A random problem: the warm start is a random active set for it.
            0 => {
                let scale = [1.0, 10.0, 100.0][rng.below(3)];
                random_data(rng, &p, scale, 0.5)
            }
            // A drift of the last one (MPC-like).
            _ => {
                let mut d = dt.clone();
                let a = [0.05, 0.5, 3.0][rng.below(3)];
                d.f.iter_mut().for_each(|x| *x += rng.uni(-a, a));
                d.v.iter_mut()
                    .filter(|x| **x < 1e30)
                    .for_each(|x| *x += rng.uni(0.0, 0.05));
                d
            }
        };
        if rng.below(if bounds_only { 2 } else { 4 }) == 0 {
            // The MPC step's warm start shifted by a stage (bounds move down, dropped at 0):
            // after a solve the factor is valid and the next solve retargets it.
            let stage = 1 + rng.below(3);
            DenseSolver::<f64>::shift_active_set(&mut iwork, p.dims, stage);
            DenseSolver::<f64>::shift_active_set(&mut iwp, p.dims, stage);
        }
        let (zw, sw) = solve(&p, &dt, &mut work, &mut iwork, QpSettings::dense());
        let (zc, sc) = solve(&p, &dt, &mut wc, &mut iwc, cold);
        let (zp, sp) = solve(&p, &dt, &mut wp, &mut iwp, QpSettings::dense());
        assert_eq!(
            (sp, &zp),
            (sw, &zw),
            "step {step}: prepared workspace differs"
        );
        assert_eq!(sc, QpStatus::Solved, "cold start on a feasible problem");
        assert_eq!(sw, QpStatus::Solved, "warm start on a feasible problem");
        for (z, warm) in [(&zw, true), (&zc, false)] {
            let viol = max_violation(&p, &dt, z);
            tally.worst_violation = tally.worst_violation.max(viol);
            assert!(
                viol <= 1e-9,
                "step {step} (warm {warm}): a Solved answer violates a constraint by {viol:e} \
                 (dims {:?})",
                p.dims
            );
        }
        let (jw, jc) = (objective(&p, &dt.f, &zw), objective(&p, &dt.f, &zc));
        assert!(
            (jw - jc).abs() <= 1e-7 * (1.0 + jc.abs()),
            "step {step}: warm objective {jw} vs cold {jc}"
        );
        tally.solved += 2;
        tally.warm_solved += 1;
    }
}

fn run(seed: u64, problems: usize, k: usize) -> Tally {
    run_shaped(seed, problems, k, false)
}

fn run_shaped(seed: u64, problems: usize, k: usize, bounds_only: bool) -> Tally {
    let mut rng = Rng(seed);
    let mut tally = Tally::default();
    for _ in 0..problems {
        fuzz_problem(&mut rng, k, bounds_only, &mut tally);
    }
    tally
}

/// Problems with bounds only (the double integrator's shape), every other solve's warm start
/// shifted: the shifted set is reached from the kept factor by removals and additions
/// (`shift_active_set`'s retargeting), checked against cold starts as above.
#[test]
fn shifted_warm_starts_on_bound_only_problems() {
    let t = run_shaped(0x51f1_7ed0_b0d5_0001, 500, 20, true);
    eprintln!("{t:?}");
    assert_eq!(t.warm_solved, 10_000);
}

#[test]
fn warm_started_solved_answers_are_feasible() {
    let t = run(0x9e37_79b9_7f4a_7c15, 1000, 20);
    eprintln!("{t:?}");
    assert_eq!(t.warm_solved, 20_000);
}

/// The long run of the same fuzz (`cargo test -p mpc-runtime --test qp_warm_fuzz -- --ignored`).
#[test]
#[ignore]
fn warm_started_solved_answers_are_feasible_long() {
    for seed in 1..=20u64 {
        let t = run(seed.wrapping_mul(0x2545_F491_4F6C_DD1D), 500, 40);
        eprintln!("seed {seed}: {t:?}");
        let t = run_shaped(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15), 500, 40, true);
        eprintln!("seed {seed}, bounds only: {t:?}");
    }
}

/// The least-distance attempt alone (`try_least_distance`, F not given), then on `None` the
/// Goldfarb–Idnani rest with F (`finish_from_unconstrained_rows`), as the controller's step
/// runs them, is the one-call `solve_from_unconstrained_rows`: the same status, iterations
/// and bit-identical z along warm-started sequences, infeasible steps among them (some
/// problems' data shifted off their feasible point), on two workspaces.
#[test]
fn split_least_distance_then_rest_is_the_one_call_solve() {
    let mut rng = Rng(0x5b11_7e57);
    let (mut undecided, mut infeasible) = (0, 0);
    for _ in 0..300 {
        let p = random_fixed(&mut rng, false);
        if p.dims.m_eq > 0 {
            continue;
        }
        let (n, m) = (p.dims.n, p.dims.m_in);
        let mut w1 = vec![0.0; dense::work_len(p.dims)];
        let mut i1 = vec![0usize; dense::iwork_len(p.dims)];
        let (mut w2, mut i2) = (w1.clone(), i1.clone());
        let settings = QpSettings::<f64>::dense();
        for _ in 0..8 {
            let mut dt = random_data(&mut rng, &p, 2.0, 0.5);
            if rng.below(5) == 0 {
                for v in dt.v.iter_mut().filter(|v| **v < 1e30) {
                    *v -= rng.uni(0.0, 2.0);
                }
            }
            let mut zu = vec![0.0; n];
            DenseQp::new(p.dims, &p.linv, &p.g, &p.w)
                .unwrap()
                .unconstrained(&dt.f, &mut zu)
                .unwrap();
            let wz: Vec<f64> = (0..m)
                .map(|i| dotp(&p.w[i * n..(i + 1) * n], &zu))
                .collect();
            let qp = DenseQp::new(p.dims, &p.linv, &p.g, &p.w).unwrap();
            let (mut z1, mut z2) = (vec![0.0; n], vec![0.0; n]);
            let one = DenseSolver::new(qp, &mut w1, &mut i1, settings)
                .unwrap()
                .solve_from_unconstrained_rows(&dt.step(), &zu, &wz, &mut z1)
                .unwrap();
            let mut s = DenseSolver::new(qp, &mut w2, &mut i2, settings).unwrap();
            let no_f = QpStep::new(&[]).ineq(&dt.v).bounds(&dt.lb, &dt.ub);
            let split = match s.try_least_distance(&no_f, &zu, &wz, &mut z2).unwrap() {
                Some(info) => info,
                None => {
                    undecided += 1;
                    s.finish_from_unconstrained_rows(&dt.step(), &zu, &wz, &mut z2)
                        .unwrap()
                }
            };
            infeasible += usize::from(one.status == QpStatus::PrimalInfeasible);
            assert_eq!(
                (one.status, one.iterations, one.active),
                (split.status, split.iterations, split.active)
            );
            let same = z1.iter().zip(&z2).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same || one.status != QpStatus::Solved, "{z1:?} vs {z2:?}");
        }
    }
    // Both outcomes of the attempt were exercised.
    assert!(
        undecided > 20 && infeasible > 20,
        "{undecided} {infeasible}"
    );
}
