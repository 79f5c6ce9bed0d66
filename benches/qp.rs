//! Criterion benchmark: the dense QP solver against Clarabel on the identical condensed QPs of
//! the benchmark problems (`tests/fixtures/mpc_benchmarks.json`), each iteration solving the
//! fixture's 15 closed-loop steps in order (the dense solver warm-started, Clarabel set up once
//! and updated, at its default tolerances).
//!
//! Run: `cargo bench --bench qp` (or `cargo bench --bench qp -- double_integrator`).

#[path = "../mpc-runtime/tests/qp_support/mod.rs"]
mod qp_support;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mpc::qp::clarabel::ClarabelQp;
use mpc::qp::dense::{self, DenseQp, DenseSolver};
use mpc::qp::{QpDims, QpSettings, QpSolver, QpStep};
use qp_support::{benchmarks, condense};

fn bench(c: &mut Criterion) {
    let all = benchmarks(include_str!("../tests/fixtures/mpc_benchmarks.json"));
    for bm in &all {
        let cd = condense(bm, bm.horizon);
        let dims = QpDims {
            n: cd.n,
            m_eq: 0,
            m_in: cd.m_in,
            bounds: true,
        };
        let steps: Vec<(Vec<f64>, Vec<f64>)> =
            bm.closed_loop.iter().map(|(x, _)| cd.rhs(x)).collect();
        let mut linv = vec![0.0; cd.n * cd.n];
        dense::inverse_factor(&cd.h, cd.n, &mut linv).unwrap();
        let qp = DenseQp::new(dims, &linv, &[], &cd.w).unwrap();
        let mut work = vec![0.0; dense::work_len(dims)];
        let mut iwork = vec![0; dense::iwork_len(dims)];
        let mut z = vec![0.0; cd.n];
        let mut g = c.benchmark_group(bm.name.as_str());
        g.sample_size(10);
        g.bench_function("dense_15_steps", |b| {
            let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
            b.iter(|| {
                s.reset();
                for (f, v) in &steps {
                    let step = QpStep::new(f).ineq(v).bounds(&cd.lb, &cd.ub);
                    s.solve(black_box(&step), &mut z).unwrap();
                }
                black_box(&z);
            })
        });
        let (f0, v0) = &steps[0];
        let step0 = QpStep::new(f0).ineq(v0).bounds(&cd.lb, &cd.ub);
        let mut cl =
            ClarabelQp::new(dims, &cd.h, &[], &cd.w, &step0, QpSettings::clarabel()).unwrap();
        g.bench_function("clarabel_15_steps", |b| {
            b.iter(|| {
                for (f, v) in &steps {
                    let step = QpStep::new(f).ineq(v).bounds(&cd.lb, &cd.ub);
                    cl.solve(black_box(&step), &mut z).unwrap();
                }
                black_box(&z);
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
