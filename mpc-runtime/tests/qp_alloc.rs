//! The dense solve allocates nothing: a counting global allocator over 100 closed-loop steps of
//! the oscillating masses (n = 90, 720 state-bound rows) and the double integrator.

mod qp_support;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use mpc_runtime::qp::dense::{self, DenseQp, DenseSolver};
use mpc_runtime::qp::{QpDims, QpSettings, QpStatus, QpStep};
use qp_support::{benchmarks, condense, matvec};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn dense_solve_does_not_allocate() {
    let all = benchmarks(include_str!("../../tests/fixtures/mpc_benchmarks.json"));
    for name in ["oscillating_masses", "double_integrator"] {
        let bm = all.iter().find(|b| b.name == name).unwrap();
        let c = condense(bm, bm.horizon);
        let dims = QpDims {
            n: c.n,
            m_eq: 0,
            m_in: c.m_in,
            bounds: true,
        };
        let mut linv = vec![0.0; c.n * c.n];
        dense::inverse_factor(&c.h, c.n, &mut linv).unwrap();
        let qp = DenseQp::new(dims, &linv, &[], &c.w).unwrap();
        let (mut work, mut iwork) = (
            vec![0.0; dense::work_len(dims)],
            vec![0; dense::iwork_len(dims)],
        );
        let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
        let mut x = bm.first_step.0.clone();
        let mut z = vec![0.0; c.n];
        let mut during = 0;
        let mut iterations = 0;
        for _ in 0..100 {
            let (f, v) = c.rhs(&x);
            let step = QpStep::new(&f).ineq(&v).bounds(&c.lb, &c.ub);
            let before = ALLOCS.load(Ordering::SeqCst);
            let info = mpc_runtime::qp::QpSolver::solve(&mut s, &step, &mut z).unwrap();
            during += ALLOCS.load(Ordering::SeqCst) - before;
            assert_eq!(info.status, QpStatus::Solved);
            iterations += info.iterations;
            let ax = matvec(&bm.a, &x, bm.nx, bm.nx);
            let bu = matvec(&bm.b, &z[..bm.nu], bm.nx, bm.nu);
            x = ax.iter().zip(&bu).map(|(a, b)| a + b).collect();
        }
        assert!(
            iterations > 0,
            "{name}: the loop must exercise active-set changes"
        );
        assert_eq!(during, 0, "{name}: allocations inside solve");
    }
}
