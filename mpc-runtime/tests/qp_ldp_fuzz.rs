//! Seeded fuzz of the least-distance dual active-set path of the dense solver (issue 16), the
//! path of every problem without equality rows, against the Goldfarb–Idnani path on the same
//! problem (forced by one all-zero equality row `0·z = 0`, which that path sets aside as a
//! consistent dependent row): random feasible QPs with paired (two-sided), duplicated and zero
//! rows, warm-started along drifting sequences and from random active sets; infeasible QPs
//! (crossing pairs); and the f32 solver against f64.
//!
//! Every `Solved` answer is checked by its own certificate, independent of either path: every
//! constraint met to 1e-9·(1 + |b|), multipliers ≥ 0 on the active set, and stationarity
//! Hz + F = Σ uᵢ nᵢ to 1e-7 (relative).

#![allow(clippy::needless_range_loop)]

use mpc_runtime::qp::dense::{self, DenseQp, DenseSolver};
use mpc_runtime::qp::{QpDims, QpSettings, QpSolver, QpStatus, QpStep};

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

fn dotp(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

struct Problem {
    n: usize,
    m: usize,
    bounds: bool,
    h: Vec<f64>,
    linv: Vec<f64>,
    w: Vec<f64>,
}

#[derive(Clone)]
struct Data {
    f: Vec<f64>,
    v: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

fn problem(rng: &mut Rng) -> Problem {
    let n = 1 + rng.below(16);
    let m = rng.below(4 * n + 1);
    let bounds = rng.below(4) != 0;
    let a: Vec<f64> = (0..n * n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let reg = [1e-3, 0.1, 1.0][rng.below(3)];
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| a[k * n + i] * a[k * n + j]).sum::<f64>();
        }
        h[i * n + i] += reg;
    }
    let mut linv = vec![0.0; n * n];
    dense::inverse_factor(&h, n, &mut linv).unwrap();
    let mut w: Vec<f64> = (0..m * n).map(|_| rng.uni(-1.0, 1.0)).collect();
    for i in 0..m {
        // Prediction-like rows: zero beyond a random length.
        if rng.below(3) == 0 {
            let len = rng.below(n + 1);
            w[i * n + len..(i + 1) * n]
                .iter_mut()
                .for_each(|x| *x = 0.0);
        }
        if i > 0 {
            match rng.below(5) {
                0 | 1 => {
                    for j in 0..n {
                        w[i * n + j] = -w[(i - 1) * n + j];
                    }
                }
                2 => {
                    for j in 0..n {
                        w[i * n + j] = w[(i - 1) * n + j];
                    }
                }
                _ => {}
            }
        }
    }
    if m > 0 && rng.below(8) == 0 {
        let i = rng.below(m);
        w[i * n..(i + 1) * n].iter_mut().for_each(|x| *x = 0.0);
    }
    Problem {
        n,
        m,
        bounds,
        h,
        linv,
        w,
    }
}

/// Data feasible at a random point (zero rows get v ≥ 0).
fn data(rng: &mut Rng, p: &Problem, scale: f64) -> Data {
    let n = p.n;
    let zf: Vec<f64> = (0..n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let f = (0..n).map(|_| rng.uni(-scale, scale)).collect();
    let v = (0..p.m)
        .map(|i| {
            if rng.below(12) == 0 {
                1e30
            } else {
                // Width 0 now and then: degenerate (weakly active) constraints.
                let width = [0.0, 0.1, 0.5][rng.below(3)];
                dotp(&p.w[i * n..(i + 1) * n], &zf) + width
            }
        })
        .collect();
    let (mut lb, mut ub) = (Vec::new(), Vec::new());
    if p.bounds {
        for &z in &zf {
            lb.push(if rng.below(6) == 0 {
                -1e30
            } else {
                z - rng.uni(0.0, 0.5)
            });
            ub.push(if rng.below(6) == 0 {
                1e30
            } else {
                z + rng.uni(0.0, 0.5)
            });
        }
    }
    Data { f, v, lb, ub }
}

fn dims(p: &Problem, m_eq: usize) -> QpDims {
    QpDims {
        n: p.n,
        m_eq,
        m_in: p.m,
        bounds: p.bounds,
    }
}

/// The answer of one path, with its active set and multipliers.
struct Answer {
    z: Vec<f64>,
    status: QpStatus,
    active: Vec<usize>,
    mult: Vec<f64>,
}

/// Solves on the least-distance path (`gi` false) or the Goldfarb–Idnani path (`gi` true).
fn solve(p: &Problem, dt: &Data, ws: &mut (Vec<f64>, Vec<usize>), gi: bool) -> Answer {
    let m_eq = usize::from(gi);
    let g = vec![0.0; m_eq * p.n];
    let d = dims(p, m_eq);
    let qp = DenseQp::new(d, &p.linv, &g, &p.w).unwrap();
    let mut s = DenseSolver::new(qp, &mut ws.0, &mut ws.1, QpSettings::dense()).unwrap();
    let q = vec![0.0; m_eq];
    let st = QpStep::new(&dt.f).eq(&q).ineq(&dt.v).bounds(&dt.lb, &dt.ub);
    let mut z = vec![0.0; p.n];
    let info = s.solve(&st, &mut z).unwrap();
    Answer {
        z,
        status: info.status,
        active: s.active_set().to_vec(),
        mult: s.multipliers().to_vec(),
    }
}

fn workspaces(p: &Problem, m_eq: usize) -> (Vec<f64>, Vec<usize>) {
    let d = dims(p, m_eq);
    (vec![0.0; dense::work_len(d)], vec![0; dense::iwork_len(d)])
}

/// Checks a Solved answer of the least-distance path by its certificate; returns the largest
/// relative violation.
fn certify(p: &Problem, dt: &Data, a: &Answer, what: &str) -> f64 {
    let n = p.n;
    let mut worst = 0.0f64;
    for i in 0..p.m {
        if dt.v[i] < 1e30 {
            let r = dotp(&p.w[i * n..(i + 1) * n], &a.z) - dt.v[i];
            worst = worst.max(r / (1.0 + dt.v[i].abs()));
        }
    }
    for j in 0..dt.lb.len() {
        worst = worst.max((dt.lb[j] - a.z[j]) / (1.0 + dt.lb[j].abs()));
        worst = worst.max((a.z[j] - dt.ub[j]) / (1.0 + dt.ub[j].abs()));
    }
    assert!(worst <= 1e-9, "{what}: violation {worst:e}");
    // Stationarity: Hz + F = Σ uᵢ nᵢ (inward normals −wᵢ, +e_j, −e_j).
    let mut r: Vec<f64> = (0..n)
        .map(|i| dotp(&p.h[i * n..(i + 1) * n], &a.z) + dt.f[i])
        .collect();
    let scale = 1.0 + r.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    for (&id, &u) in a.active.iter().zip(&a.mult) {
        assert!(u >= -1e-9 * scale, "{what}: negative multiplier {u}");
        if id < p.m {
            for j in 0..n {
                r[j] += u * p.w[id * n + j];
            }
        } else if id < p.m + n {
            r[id - p.m] -= u;
        } else {
            r[id - p.m - n] += u;
        }
    }
    let res = r.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    assert!(res <= 1e-7 * scale, "{what}: stationarity residual {res:e}");
    worst
}

#[test]
fn least_distance_path_matches_goldfarb_idnani_and_certifies_its_answers() {
    let mut rng = Rng(0x1DA9_0016);
    let (mut solved, mut compared, mut worst) = (0, 0, 0.0f64);
    for case in 0..400 {
        let p = problem(&mut rng);
        let mut ws = workspaces(&p, 0);
        let mut wg = workspaces(&p, 1);
        let mut dt = data(&mut rng, &p, 10.0);
        for k in 0..12 {
            dt = if rng.below(3) == 0 {
                let scale = [1.0, 10.0, 100.0][rng.below(3)];
                data(&mut rng, &p, scale)
            } else {
                let mut d = dt.clone();
                let a = [0.05, 0.5, 3.0][rng.below(3)];
                d.f.iter_mut().for_each(|x| *x += rng.uni(-a, a));
                d
            };
            let what = format!("case {case} step {k} (n {} m {})", p.n, p.m);
            let a = solve(&p, &dt, &mut ws, false);
            let b = solve(&p, &dt, &mut wg, true);
            assert_ne!(a.status, QpStatus::NumericalError, "{what}");
            if a.status == QpStatus::Solved {
                solved += 1;
                worst = worst.max(certify(&p, &dt, &a, &what));
            }
            if a.status == QpStatus::Solved && b.status == QpStatus::Solved {
                compared += 1;
                let d =
                    a.z.iter()
                        .zip(&b.z)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max);
                assert!(
                    d <= 1e-6 * (1.0 + b.z.iter().fold(0.0f64, |s, x| s.max(x.abs()))),
                    "{what}: paths differ by {d:e}"
                );
            }
            // The data is feasible by construction: both must solve.
            assert_eq!(a.status, QpStatus::Solved, "{what}");
        }
    }
    assert!(solved >= 4000 && compared >= 4000, "{solved} {compared}");
    assert!(worst <= 1e-9);
}

#[test]
fn crossing_pairs_are_infeasible_never_solved() {
    let mut rng = Rng(0x0B57_AC1E);
    let mut infeasible = 0;
    for case in 0..300 {
        let p = problem(&mut rng);
        if p.m < 2 {
            continue;
        }
        let mut dt = data(&mut rng, &p, 10.0);
        // Rows i and i+1 as an exact pair with w z ≤ v and −w z ≤ −v − gap: empty.
        let i = rng.below(p.m - 1);
        let n = p.n;
        let row: Vec<f64> = (0..n).map(|_| rng.uni(-1.0, 1.0)).collect();
        let mut p = p;
        p.w[i * n..(i + 1) * n].copy_from_slice(&row);
        for j in 0..n {
            p.w[(i + 1) * n + j] = -row[j];
        }
        dt.v[i] = rng.uni(-1.0, 1.0);
        dt.v[i + 1] = -dt.v[i] - rng.uni(0.01, 1.0);
        let mut ws = workspaces(&p, 0);
        // Warm-started from a feasible solve first.
        let feasible = data(&mut rng, &p, 1.0);
        let _ = solve(&p, &feasible, &mut ws, false);
        let a = solve(&p, &dt, &mut ws, false);
        assert_ne!(a.status, QpStatus::Solved, "case {case}");
        infeasible += usize::from(a.status == QpStatus::PrimalInfeasible);
    }
    assert!(infeasible > 200, "{infeasible}");
}

#[test]
fn f32_answers_are_within_1e_4_of_f64() {
    let mut rng = Rng(0xF32F_0016);
    let mut compared = 0;
    for case in 0..200 {
        let mut p = problem(&mut rng);
        // Well-conditioned H (as the MPC Hessians with R > 0): f32 resolves it.
        let n = p.n;
        for i in 0..n {
            p.h[i * n + i] += 1.0;
        }
        dense::inverse_factor(&p.h, n, &mut p.linv).unwrap();
        let dt = data(&mut rng, &p, 1.0);
        let mut ws = workspaces(&p, 0);
        let a = solve(&p, &dt, &mut ws, false);
        let c = |x: &[f64]| x.iter().map(|v| *v as f32).collect::<Vec<f32>>();
        let d = dims(&p, 0);
        let (linv, w) = (c(&p.linv), c(&p.w));
        let qp = DenseQp::new(d, &linv, &[], &w).unwrap();
        let mut work = vec![0.0f32; dense::work_len(d)];
        let mut iwork = vec![0; dense::iwork_len(d)];
        let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
        let (f, v, lb, ub) = (c(&dt.f), c(&dt.v), c(&dt.lb), c(&dt.ub));
        let st = QpStep::new(&f).ineq(&v).bounds(&lb, &ub);
        let mut z = vec![0.0f32; n];
        let info = s.solve(&st, &mut z).unwrap();
        if a.status == QpStatus::Solved && info.status == QpStatus::Solved {
            compared += 1;
            let e = z
                .iter()
                .zip(&a.z)
                .map(|(x, y)| (*x as f64 - y).abs())
                .fold(0.0, f64::max);
            assert!(
                e <= 1e-4 * (1.0 + a.z.iter().fold(0.0f64, |s, x| s.max(x.abs()))),
                "case {case}: f32 off by {e:e}"
            );
        }
    }
    assert!(compared > 150, "{compared}");
}
