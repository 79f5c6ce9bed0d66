//! The four benchmark MPC problems (`tests/fixtures/mpc_benchmarks.json`): the first-step U of the
//! condensed QP to 1e-6 with both solvers, and the 15-step closed loops with the warm-started
//! dense solver.

mod qp_support;

use mpc_runtime::qp::dense::{self, DenseQp, DenseSolver};
use mpc_runtime::qp::{QpDims, QpSettings, QpSolver, QpStatus, QpStep};
use qp_support::{Benchmark, Condensed, benchmarks, condense, matvec};

fn all() -> Vec<Benchmark> {
    benchmarks(include_str!("../../tests/fixtures/mpc_benchmarks.json"))
}

fn dims(c: &Condensed) -> QpDims {
    QpDims {
        n: c.n,
        m_eq: 0,
        m_in: c.m_in,
        bounds: true,
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn dense_first_step_matches_reference() {
    for bm in all() {
        let c = condense(&bm, bm.horizon);
        let d = dims(&c);
        let mut linv = vec![0.0; c.n * c.n];
        dense::inverse_factor(&c.h, c.n, &mut linv).unwrap();
        let qp = DenseQp::new(d, &linv, &[], &c.w).unwrap();
        let (mut work, mut iwork) = (vec![0.0; dense::work_len(d)], vec![0; dense::iwork_len(d)]);
        let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
        let (x0, u_ref) = &bm.first_step;
        let (f, v) = c.rhs(x0);
        let mut z = vec![0.0; c.n];
        let info = s
            .solve(&QpStep::new(&f).ineq(&v).bounds(&c.lb, &c.ub), &mut z)
            .unwrap();
        assert_eq!(info.status, QpStatus::Solved, "{}", bm.name);
        let e = max_diff(&z, u_ref);
        eprintln!(
            "dense {}: n={} m_in={} iters={} active={} max|U−U_ref|={e:e}",
            bm.name, c.n, c.m_in, info.iterations, info.active
        );
        assert!(e <= 1e-6, "{}: {e}", bm.name);
    }
}

#[cfg(feature = "clarabel")]
#[test]
fn clarabel_first_step_matches_reference() {
    use mpc_runtime::qp::clarabel::ClarabelQp;
    for bm in all() {
        let c = condense(&bm, bm.horizon);
        let (x0, u_ref) = &bm.first_step;
        let (f, v) = c.rhs(x0);
        let step = QpStep::new(&f).ineq(&v).bounds(&c.lb, &c.ub);
        let mut s = ClarabelQp::new(
            dims(&c),
            &c.h,
            &[],
            &c.w,
            &step,
            QpSettings::clarabel_tight(),
        )
        .unwrap();
        let mut z = vec![0.0; c.n];
        let info = s.solve(&step, &mut z).unwrap();
        assert_eq!(info.status, QpStatus::Solved, "{}", bm.name);
        let e = max_diff(&z, u_ref);
        eprintln!(
            "clarabel {}: iters={} max|U−U_ref|={e:e}",
            bm.name, info.iterations
        );
        assert!(e <= 1e-6, "{}: {e}", bm.name);
    }
}

#[test]
fn dense_closed_loops_match_reference() {
    for bm in all() {
        let c = condense(&bm, bm.horizon);
        let d = dims(&c);
        let mut linv = vec![0.0; c.n * c.n];
        dense::inverse_factor(&c.h, c.n, &mut linv).unwrap();
        let qp = DenseQp::new(d, &linv, &[], &c.w).unwrap();
        let (mut work, mut iwork) = (vec![0.0; dense::work_len(d)], vec![0; dense::iwork_len(d)]);
        let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
        let mut x = bm.closed_loop[0].0.clone();
        let mut z = vec![0.0; c.n];
        for (k, (x_ref, u_ref)) in bm.closed_loop.iter().enumerate() {
            assert!(max_diff(&x, x_ref) <= 1e-6, "{} step {k}: x", bm.name);
            let (f, v) = c.rhs(&x);
            let info = s
                .solve(&QpStep::new(&f).ineq(&v).bounds(&c.lb, &c.ub), &mut z)
                .unwrap();
            assert_eq!(info.status, QpStatus::Solved, "{} step {k}", bm.name);
            let u = &z[..bm.nu];
            assert!(
                max_diff(u, u_ref) <= 1e-6,
                "{} step {k}: u {u:?} ref {u_ref:?}",
                bm.name
            );
            let ax = matvec(&bm.a, &x, bm.nx, bm.nx);
            let bu = matvec(&bm.b, u, bm.nx, bm.nu);
            x = ax.iter().zip(&bu).map(|(a, b)| a + b).collect();
        }
    }
}
