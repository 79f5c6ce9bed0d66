//! `step` of the controllers `#[mpc::linear_mpc]` emits allocates nothing: a counting global
//! allocator (counting on the test's own thread only) over 100 closed-loop steps of each
//! benchmark controller, constrained steps, warm starts and an infeasible state included.

#[path = "../examples/bench_models/mod.rs"]
mod bench_models;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use bench_models::{
    Afti16, Afti16Mpc, DoubleIntegrator, DoubleIntegratorMpc, Masses, MassesMpc, Quadrotor,
    QuadrotorMpc,
};
use mpc::controller::MpcStatus;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNT_HERE.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if COUNT_HERE.try_with(|c| c.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(p, l, new) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCS.load(Ordering::SeqCst);
    COUNT_HERE.with(|c| c.set(true));
    let r = f();
    COUNT_HERE.with(|c| c.set(false));
    (ALLOCS.load(Ordering::SeqCst) - before, r)
}

/// xorshift64*, uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// 100 closed-loop steps from `x0` with disturbances of amplitude `amp` on the entries from
/// `from` on, then one step at an infeasible state. Returns (allocations during the steps,
/// total QP iterations, statuses seen).
macro_rules! closed_loop {
    ($plant:ty, $ctrl:ty, $x0:expr, $amp:expr, $from:expr, $bad:expr) => {{
        type P = $plant;
        const NX: usize = P::NX;
        const NU: usize = P::NU;
        let mut ctrl = Box::new(<$ctrl>::new());
        let mut rng = Rng(0x5EED);
        let mut x: [f64; NX] = $x0;
        let mut allocs = 0;
        let mut iters = 0u32;
        let mut statuses = Vec::new();
        let from: usize = $from;
        for _ in 0..100 {
            let (a, s) = allocations(|| ctrl.step(&x));
            allocs += a;
            let s = s.expect("finite state");
            iters += s.iterations;
            statuses.push(s.status);
            let mut next = [0.0; NX];
            for i in 0..NX {
                for j in 0..NX {
                    next[i] += P::A[i * NX + j] * x[j];
                }
                for j in 0..NU {
                    next[i] += P::B[i * NU + j] * s.u[j];
                }
                if i >= from {
                    next[i] += $amp * rng.next();
                }
            }
            x = next;
        }
        let (a, s) = allocations(|| ctrl.step(&$bad));
        allocs += a;
        statuses.push(s.expect("finite state").status);
        let (a, s) = allocations(|| ctrl.step(&[f64::NAN; NX]));
        allocs += a;
        assert!(s.is_err(), "a NaN state is an error");
        (allocs, iters, statuses)
    }};
}

#[test]
fn emitted_steps_do_not_allocate() {
    let mut x0 = [0.0; 12];
    x0[..6].copy_from_slice(&[1.2, -0.8, 0.5, 1.4, -1.1, 0.3]);
    let (a, it, st) = closed_loop!(Masses, MassesMpc<f64>, x0, 0.5, 6, [5.0; 12]);
    assert_eq!(a, 0, "masses: {a} allocations in step");
    assert!(
        it > 0,
        "the masses loop exercised the active-set iterations"
    );
    assert!(st.contains(&MpcStatus::Infeasible), "{st:?}");

    let (a, it, _) = closed_loop!(
        DoubleIntegrator,
        DoubleIntegratorMpc<f64>,
        [10.0, 0.0],
        0.01,
        0,
        [20.0, 0.0]
    );
    assert_eq!(a, 0, "double integrator: {a} allocations in step");
    assert!(it > 0);

    let mut xq = [0.0; 12];
    xq[5] = 0.5;
    let mut bad = [0.0; 12];
    bad[5] = -3.0;
    let (a, _, _) = closed_loop!(Quadrotor, QuadrotorMpc<f64>, xq, 0.01, 0, bad);
    assert_eq!(a, 0, "quadrotor: {a} allocations in step");

    let (a, _, _) = closed_loop!(
        Afti16,
        Afti16Mpc<f64>,
        [0.0, 0.0, 0.0, 0.0],
        0.01,
        0,
        [0.0, 2.0, 0.0, 0.0]
    );
    assert_eq!(a, 0, "AFTI-16: {a} allocations in step");
}

/// The pendulum under the nonlinear MPC with every constraint kind: input limits, rate limits
/// and a soft state bound.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 20, substeps = 2, q = [10.0, 1.0], r = [0.1],
    x_ref = [3.141592653589793, 0.0], u_min = [-5.0], u_max = [5.0], du_min = [-1.0],
    du_max = [1.0], x_min = [-10.0, -2.0], x_max = [10.0, 2.0], soft_penalty = 100.0,
)]
pub struct RatePendulum;

/// `prepare`, `feedback`, `step` and `solve` of `#[nonlinear_mpc]` allocate nothing, with the
/// rate rows and the slacks in the QP, also from a state violating the soft bound.
#[test]
fn nonlinear_mpc_steps_do_not_allocate() {
    use mpc::__private::nalgebra::SVector;
    let mut c = RatePendulumNmpc::<f64>::new(RatePendulum);
    let mut x = [0.3, 2.5];
    let (n, ok) = allocations(|| {
        let mut ok = true;
        c.set_previous_input(&SVector::<f64, 1>::new(0.0)).unwrap();
        for k in 0..60 {
            let xs = SVector::<f64, 2>::from_column_slice(&x);
            let s = if k % 10 == 9 {
                c.solve(&xs)
            } else {
                c.prepare().and_then(|_| c.feedback(&xs))
            }
            .unwrap();
            ok &= s.u[0].abs() <= 5.0;
            // A crude Euler plant (no allocation either).
            x = [
                x[0] + 0.05 * x[1],
                x[1] + 0.05 * (-9.81 * x[0].sin() + s.u[0]),
            ];
        }
        ok
    });
    assert!(ok);
    assert_eq!(n, 0, "{n} allocations in the nonlinear MPC's steps");
}
