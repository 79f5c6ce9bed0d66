//! Random QPs (seeded): the dense solver satisfies the KKT conditions and agrees with clarabel;
//! degenerate, dependent, infeasible and non-finite cases; the iteration limit.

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
    /// Uniform in [a, b).
    fn uni(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A QP with its data owned.
#[derive(Clone, Debug)]
struct Problem {
    dims: QpDims,
    h: Vec<f64>,
    f: Vec<f64>,
    g: Vec<f64>,
    q: Vec<f64>,
    w: Vec<f64>,
    v: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
}

impl Problem {
    fn step(&self) -> QpStep<'_, f64> {
        QpStep::new(&self.f)
            .eq(&self.q)
            .ineq(&self.v)
            .bounds(&self.lb, &self.ub)
    }
}

/// A random feasible QP: constraints built around a random point z_f that satisfies them.
fn random_problem(rng: &mut Rng) -> Problem {
    let n = 1 + rng.below(12);
    let m_eq = rng.below(n / 2 + 1);
    let m_in = rng.below(2 * n + 1);
    let bounds = rng.below(2) == 0;
    let mut m = vec![0.0; n * n];
    for x in m.iter_mut() {
        *x = rng.uni(-1.0, 1.0);
    }
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| m[k * n + i] * m[k * n + j]).sum::<f64>();
        }
        h[i * n + i] += 0.1;
    }
    let f: Vec<f64> = (0..n).map(|_| rng.uni(-10.0, 10.0)).collect();
    let zf: Vec<f64> = (0..n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let g: Vec<f64> = (0..m_eq * n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let q: Vec<f64> = (0..m_eq)
        .map(|i| dotp(&g[i * n..(i + 1) * n], &zf))
        .collect();
    let w: Vec<f64> = (0..m_in * n).map(|_| rng.uni(-1.0, 1.0)).collect();
    let v: Vec<f64> = (0..m_in)
        .map(|i| {
            if rng.below(8) == 0 {
                1e30
            } else {
                dotp(&w[i * n..(i + 1) * n], &zf) + rng.uni(0.0, 0.5)
            }
        })
        .collect();
    let (mut lb, mut ub) = (Vec::new(), Vec::new());
    if bounds {
        for &z in zf.iter() {
            lb.push(if rng.below(5) == 0 {
                f64::NEG_INFINITY
            } else {
                z - rng.uni(0.0, 0.5)
            });
            ub.push(if rng.below(5) == 0 {
                1e30
            } else {
                z + rng.uni(0.0, 0.5)
            });
        }
    }
    let dims = QpDims {
        n,
        m_eq,
        m_in,
        bounds,
    };
    Problem {
        dims,
        h,
        f,
        g,
        q,
        w,
        v,
        lb,
        ub,
    }
}

fn dotp(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Dense solve; returns z, status, iterations, active ids and multipliers.
fn dense_solve(
    p: &Problem,
    settings: QpSettings<f64>,
) -> (Vec<f64>, QpStatus, Vec<usize>, Vec<f64>) {
    let n = p.dims.n;
    let mut linv = vec![0.0; n * n];
    dense::inverse_factor(&p.h, n, &mut linv).unwrap();
    let qp = DenseQp::new(p.dims, &linv, &p.g, &p.w).unwrap();
    let mut work = vec![0.0; dense::work_len(p.dims)];
    let mut iwork = vec![0; dense::iwork_len(p.dims)];
    let mut s = DenseSolver::new(qp, &mut work, &mut iwork, settings).unwrap();
    let mut z = vec![0.0; n];
    let info = s.solve(&p.step(), &mut z).unwrap();
    (
        z,
        info.status,
        s.active_set().to_vec(),
        s.multipliers().to_vec(),
    )
}

#[cfg(feature = "clarabel")]
fn clarabel_solve(p: &Problem) -> (Vec<f64>, QpStatus) {
    use mpc_runtime::qp::clarabel::ClarabelQp;
    let mut s = ClarabelQp::new(
        p.dims,
        &p.h,
        &p.g,
        &p.w,
        &p.step(),
        QpSettings::clarabel_tight(),
    )
    .unwrap();
    let mut z = vec![0.0; p.dims.n];
    let info = s.solve(&p.step(), &mut z).unwrap();
    (z, info.status)
}

/// Inward normal and right-hand side (nᵀz ≥ b, or = b for equalities) of constraint `id`.
fn constraint(p: &Problem, id: usize) -> (Vec<f64>, f64) {
    let QpDims { n, m_eq, m_in, .. } = p.dims;
    let mut e = vec![0.0; n];
    if id < m_eq {
        (p.g[id * n..(id + 1) * n].to_vec(), p.q[id])
    } else if id < m_eq + m_in {
        let i = id - m_eq;
        (
            p.w[i * n..(i + 1) * n].iter().map(|x| -x).collect(),
            -p.v[i],
        )
    } else if id < m_eq + m_in + n {
        let j = id - m_eq - m_in;
        e[j] = 1.0;
        (e, p.lb[j])
    } else {
        let j = id - m_eq - m_in - n;
        e[j] = -1.0;
        (e, -p.ub[j])
    }
}

/// Checks the KKT conditions: primal feasibility, stationarity Hz + F = Σ uᵢnᵢ, u ≥ 0 on
/// inequalities, and active constraints tight.
fn check_kkt(p: &Problem, z: &[f64], active: &[usize], u: &[f64], tol: f64) {
    let QpDims {
        n,
        m_eq,
        m_in,
        bounds,
    } = p.dims;
    for i in 0..m_eq {
        let r = dotp(&p.g[i * n..(i + 1) * n], z) - p.q[i];
        assert!(r.abs() <= tol, "equality {i} residual {r}");
    }
    for i in 0..m_in {
        let r = dotp(&p.w[i * n..(i + 1) * n], z) - p.v[i];
        assert!(r <= tol, "row {i} violated by {r}");
    }
    if bounds {
        for j in 0..n {
            assert!(
                z[j] >= p.lb[j] - tol && z[j] <= p.ub[j] + tol,
                "bound {j}: {}",
                z[j]
            );
        }
    }
    let mut grad: Vec<f64> = (0..n)
        .map(|i| dotp(&p.h[i * n..(i + 1) * n], z) + p.f[i])
        .collect();
    for (k, &id) in active.iter().enumerate() {
        let (nv, b) = constraint(p, id);
        if id >= m_eq {
            assert!(u[k] >= -tol, "negative multiplier {} of {id}", u[k]);
        }
        let s = dotp(&nv, z) - b;
        assert!(s.abs() <= tol, "active {id} not tight: {s}");
        for i in 0..n {
            grad[i] -= u[k] * nv[i];
        }
    }
    let r = grad.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(r <= tol * 10.0, "stationarity residual {r}");
}

#[test]
fn random_feasible_qps_satisfy_kkt() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut total_active = 0;
    for case in 0..400 {
        let p = random_problem(&mut rng);
        let (z, st, active, u) = dense_solve(&p, QpSettings::dense());
        assert_eq!(st, QpStatus::Solved, "case {case}: {p:?}");
        check_kkt(&p, &z, &active, &u, 1e-8);
        total_active += active.len() - p.dims.m_eq;
    }
    // The generator must exercise the active-set machinery, not only unconstrained optima.
    assert!(
        total_active > 400,
        "only {total_active} active inequalities in 400 problems"
    );
}

#[cfg(feature = "clarabel")]
#[test]
fn random_feasible_qps_dense_agrees_with_clarabel() {
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    let mut worst: f64 = 0.0;
    for case in 0..200 {
        let p = random_problem(&mut rng);
        let (zd, st, _, _) = dense_solve(&p, QpSettings::dense());
        let (zc, sc) = clarabel_solve(&p);
        assert_eq!(st, QpStatus::Solved, "case {case}");
        assert_eq!(sc, QpStatus::Solved, "case {case}");
        let d = zd
            .iter()
            .zip(&zc)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        worst = worst.max(d);
        assert!(d <= 1e-6, "case {case}: dense {zd:?} clarabel {zc:?}");
    }
    eprintln!("max |z_dense − z_clarabel| over 200 random QPs: {worst:e}");
}

/// Warm start from the previous active set gives the same answers as a cold start, on a
/// sequence of slowly varying problems (as MPC steps), with fewer iterations in total.
#[test]
fn warm_start_matches_cold_start() {
    let mut rng = Rng(42);
    for _ in 0..20 {
        let mut p = random_problem(&mut rng);
        let n = p.dims.n;
        let mut linv = vec![0.0; n * n];
        dense::inverse_factor(&p.h, n, &mut linv).unwrap();
        let (mut wk, mut iwk) = (
            vec![0.0; dense::work_len(p.dims)],
            vec![0; dense::iwork_len(p.dims)],
        );
        let (mut wc, mut iwc) = (wk.clone(), iwk.clone());
        let (mut it_warm, mut it_cold) = (0, 0);
        for _ in 0..15 {
            for x in p.f.iter_mut() {
                *x += rng.uni(-0.5, 0.5);
            }
            let qp = DenseQp::new(p.dims, &linv, &p.g, &p.w).unwrap();
            let mut warm = DenseSolver::new(qp, &mut wk, &mut iwk, QpSettings::dense()).unwrap();
            let mut zw = vec![0.0; n];
            let iw = warm.solve(&p.step(), &mut zw).unwrap();
            let cold_settings = QpSettings {
                warm_start: false,
                ..QpSettings::dense()
            };
            let mut cold = DenseSolver::new(qp, &mut wc, &mut iwc, cold_settings).unwrap();
            let mut zc = vec![0.0; n];
            let ic = cold.solve(&p.step(), &mut zc).unwrap();
            assert_eq!((iw.status, ic.status), (QpStatus::Solved, QpStatus::Solved));
            let d = zw
                .iter()
                .zip(&zc)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d <= 1e-9, "warm {zw:?} cold {zc:?}");
            it_warm += iw.iterations;
            it_cold += ic.iterations;
        }
        assert!(it_warm <= it_cold + 15, "warm {it_warm} vs cold {it_cold}");
    }
}

/// A 2-D problem with a degenerate vertex: many constraints (duplicated rows, rows equal to
/// bounds, a redundant row) pass through the optimum (1, 1).
#[test]
fn degenerate_and_duplicate_constraints() {
    // min (z1 − 3)² + (z2 − 3)² s.t. z ≤ 1 as bounds, and as rows (twice), and z1 + z2 ≤ 2.
    let p = Problem {
        dims: QpDims {
            n: 2,
            m_eq: 0,
            m_in: 5,
            bounds: true,
        },
        h: vec![2.0, 0.0, 0.0, 2.0],
        f: vec![-6.0, -6.0],
        g: vec![],
        q: vec![],
        w: vec![1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0],
        v: vec![1.0, 1.0, 1.0, 1.0, 2.0],
        lb: vec![-5.0, -5.0],
        ub: vec![1.0, 1.0],
    };
    let (z, st, active, u) = dense_solve(&p, QpSettings::dense());
    assert_eq!(st, QpStatus::Solved);
    assert!(
        (z[0] - 1.0).abs() < 1e-12 && (z[1] - 1.0).abs() < 1e-12,
        "{z:?}"
    );
    assert!(
        active.len() <= 2,
        "only independent constraints are active: {active:?}"
    );
    check_kkt(&p, &z, &active, &u, 1e-10);
    #[cfg(feature = "clarabel")]
    {
        let (zc, sc) = clarabel_solve(&p);
        assert_eq!(sc, QpStatus::Solved);
        assert!(
            (zc[0] - 1.0).abs() < 1e-6 && (zc[1] - 1.0).abs() < 1e-6,
            "{zc:?}"
        );
    }
}

/// Dependent but consistent equalities (a row repeated and a combination) are accepted.
#[test]
fn dependent_consistent_equalities() {
    let p = Problem {
        dims: QpDims {
            n: 3,
            m_eq: 3,
            m_in: 0,
            bounds: false,
        },
        h: vec![2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0],
        f: vec![0.0, 0.0, 0.0],
        g: vec![1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0],
        q: vec![1.0, 1.0, 2.0],
        w: vec![],
        v: vec![],
        lb: vec![],
        ub: vec![],
    };
    let (z, st, _, _) = dense_solve(&p, QpSettings::dense());
    assert_eq!(st, QpStatus::Solved);
    // min |z|² on z1 + z2 = 1, z2 + z3 = 1: z = (1/3, 2/3, 1/3).
    let want = [1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0];
    assert!(
        z.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
        "{z:?}"
    );
}

fn infeasible_problems() -> Vec<(&'static str, Problem)> {
    let base = Problem {
        dims: QpDims {
            n: 2,
            m_eq: 0,
            m_in: 0,
            bounds: false,
        },
        h: vec![2.0, 0.0, 0.0, 20.0],
        f: vec![4.0, 60.0],
        g: vec![],
        q: vec![],
        w: vec![],
        v: vec![],
        lb: vec![],
        ub: vec![],
    };
    vec![
        (
            "row against bounds",
            Problem {
                dims: QpDims {
                    n: 2,
                    m_eq: 0,
                    m_in: 1,
                    bounds: true,
                },
                w: vec![1.0, 1.0],
                v: vec![-10.0],
                lb: vec![0.0, 0.0],
                ub: vec![1e30, 1e30],
                ..base.clone()
            },
        ),
        (
            "two opposite rows",
            Problem {
                dims: QpDims {
                    n: 2,
                    m_eq: 0,
                    m_in: 2,
                    bounds: false,
                },
                w: vec![1.0, 1.0, -1.0, -1.0],
                v: vec![-1.0, -1.0],
                ..base.clone()
            },
        ),
        (
            "inconsistent equalities",
            Problem {
                dims: QpDims {
                    n: 2,
                    m_eq: 2,
                    m_in: 0,
                    bounds: false,
                },
                g: vec![1.0, 1.0, 2.0, 2.0],
                q: vec![1.0, 3.0],
                ..base.clone()
            },
        ),
        (
            "equality against bounds",
            Problem {
                dims: QpDims {
                    n: 2,
                    m_eq: 1,
                    m_in: 0,
                    bounds: true,
                },
                g: vec![1.0, 1.0],
                q: vec![5.0],
                lb: vec![-1.0, -1.0],
                ub: vec![1.0, 1.0],
                ..base.clone()
            },
        ),
        (
            "crossing bounds",
            Problem {
                dims: QpDims {
                    n: 2,
                    m_eq: 0,
                    m_in: 0,
                    bounds: true,
                },
                lb: vec![1.0, 0.0],
                ub: vec![0.0, 1.0],
                ..base.clone()
            },
        ),
    ]
}

#[test]
fn infeasible_is_reported() {
    for (name, p) in infeasible_problems() {
        let (_, st, _, _) = dense_solve(&p, QpSettings::dense());
        assert_eq!(st, QpStatus::PrimalInfeasible, "dense: {name}");
        #[cfg(feature = "clarabel")]
        {
            let (_, sc) = clarabel_solve(&p);
            assert_eq!(sc, QpStatus::PrimalInfeasible, "clarabel: {name}");
        }
    }
}

#[test]
fn non_finite_data_is_reported_before_solving() {
    let base = Problem {
        dims: QpDims {
            n: 2,
            m_eq: 0,
            m_in: 1,
            bounds: true,
        },
        h: vec![2.0, 0.0, 0.0, 20.0],
        f: vec![4.0, 60.0],
        g: vec![],
        q: vec![],
        w: vec![1.0, 1.0],
        v: vec![2.0],
        lb: vec![-1e30, -1e30],
        ub: vec![f64::INFINITY, 1e30],
    };
    let bad = [
        Problem {
            f: vec![f64::NAN, 60.0],
            ..base.clone()
        },
        Problem {
            f: vec![f64::INFINITY, 60.0],
            ..base.clone()
        },
        Problem {
            v: vec![f64::NAN],
            ..base.clone()
        },
        Problem {
            v: vec![f64::NEG_INFINITY],
            ..base.clone()
        },
        Problem {
            lb: vec![f64::INFINITY, 0.0],
            ..base.clone()
        },
        Problem {
            ub: vec![f64::NAN, 0.0],
            ..base.clone()
        },
    ];
    // Infinite "none" bounds in the base are fine.
    assert_eq!(dense_solve(&base, QpSettings::dense()).1, QpStatus::Solved);
    for p in &bad {
        let (z, st, _, _) = dense_solve(p, QpSettings::dense());
        assert_eq!(st, QpStatus::NonFiniteData, "{p:?}");
        assert!(z.iter().all(|x| x.is_nan()), "no silent numbers: {z:?}");
        #[cfg(feature = "clarabel")]
        {
            use mpc_runtime::qp::clarabel::ClarabelQp;
            let mut s = ClarabelQp::new(
                p.dims,
                &p.h,
                &p.g,
                &p.w,
                &base.step(),
                QpSettings::clarabel(),
            )
            .unwrap();
            let mut z = vec![0.0; 2];
            assert_eq!(
                s.solve(&p.step(), &mut z).unwrap().status,
                QpStatus::NonFiniteData
            );
        }
    }
}

#[test]
fn iteration_limit_is_reported() {
    // min ½|z − c|² with c far outside the box [0, 1]^6: six bounds become active one at a time.
    let n = 6;
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        h[i * n + i] = 1.0;
    }
    let p = Problem {
        dims: QpDims {
            n,
            m_eq: 0,
            m_in: 0,
            bounds: true,
        },
        h,
        f: vec![-5.0; n],
        g: vec![],
        q: vec![],
        w: vec![],
        v: vec![],
        lb: vec![0.0; n],
        ub: vec![1.0; n],
    };
    let (_, st, _, _) = dense_solve(
        &p,
        QpSettings {
            max_iter: 3,
            ..QpSettings::dense()
        },
    );
    assert_eq!(st, QpStatus::MaxIterations);
    let (z, st, _, _) = dense_solve(&p, QpSettings::dense());
    assert_eq!(st, QpStatus::Solved);
    assert!(z.iter().all(|x| (x - 1.0).abs() < 1e-14));
    #[cfg(feature = "clarabel")]
    {
        use mpc_runtime::qp::clarabel::ClarabelQp;
        let set = QpSettings {
            max_iter: 1,
            ..QpSettings::clarabel()
        };
        let mut s = ClarabelQp::new(p.dims, &p.h, &p.g, &p.w, &p.step(), set).unwrap();
        let mut z = vec![0.0; n];
        assert_eq!(
            s.solve(&p.step(), &mut z).unwrap().status,
            QpStatus::MaxIterations
        );
    }
}

/// A long warm-started sequence (past the periodic rebuild of the factors), also through the
/// entry point given the unconstrained optimum and W times it: same answers as cold solves.
#[test]
fn long_warm_sequence_with_precomputed_unconstrained() {
    let mut rng = Rng(7);
    let mut p = loop {
        let p = random_problem(&mut rng);
        if p.dims.n >= 6 && p.dims.m_in >= 4 && p.dims.m_eq == 0 {
            break p;
        }
    };
    let n = p.dims.n;
    let mut linv = vec![0.0; n * n];
    dense::inverse_factor(&p.h, n, &mut linv).unwrap();
    let (mut wk, mut iwk) = (
        vec![0.0; dense::work_len(p.dims)],
        vec![0; dense::iwork_len(p.dims)],
    );
    let (mut wc, mut iwc) = (wk.clone(), iwk.clone());
    let f0 = p.f.clone();
    let mut reused = 0;
    for k in 0..600 {
        // Slowly rotating linear term: the active set changes now and then.
        let a = k as f64 * 0.05;
        for (i, x) in p.f.iter_mut().enumerate() {
            *x = f0[i] * a.cos() + 3.0 * (a + i as f64).sin();
        }
        let qp = DenseQp::new(p.dims, &linv, &p.g, &p.w).unwrap();
        let mut z_unc = vec![0.0; n];
        qp.unconstrained(&p.f, &mut z_unc).unwrap();
        let wz: Vec<f64> = (0..p.dims.m_in)
            .map(|i| dotp(&p.w[i * n..(i + 1) * n], &z_unc))
            .collect();
        let mut warm = DenseSolver::new(qp, &mut wk, &mut iwk, QpSettings::dense()).unwrap();
        let mut zw = vec![0.0; n];
        let iw = warm
            .solve_from_unconstrained_rows(&p.step(), &z_unc, &wz, &mut zw)
            .unwrap();
        let cold_settings = QpSettings {
            warm_start: false,
            ..QpSettings::dense()
        };
        let mut cold = DenseSolver::new(qp, &mut wc, &mut iwc, cold_settings).unwrap();
        let mut zc = vec![0.0; n];
        let ic = cold.solve(&p.step(), &mut zc).unwrap();
        assert_eq!(
            (iw.status, ic.status),
            (QpStatus::Solved, QpStatus::Solved),
            "step {k}"
        );
        let d = zw
            .iter()
            .zip(&zc)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d <= 1e-9, "step {k}: warm {zw:?} cold {zc:?}");
        if iw.iterations == 0 && iw.active > 0 {
            reused += 1;
        }
    }
    assert!(
        reused > 100,
        "the warm start should often need no change ({reused})"
    );
}
