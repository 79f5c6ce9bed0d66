//! Closed-loop Monte Carlo over 1,000 seeded initial states for each MPC example (the
//! controllers of `examples/`, whose files are compiled into this test): no error and no panic, every applied input
//! within its bounds whatever the status, and the state bounds honoured at the next step
//! whenever the QP was solved (feasible). Statuses are counted and printed.
#![allow(clippy::excessive_precision)]
// Each example file brings its own `mod common;`: the helpers are compiled once per example.
#![allow(clippy::duplicate_mod)]

use mpc::controller::MpcStatus;

// The controllers are the examples' own declarations, compiled into this test.
#[path = "mpc_qp_parts.rs"]
mod qp_parts;
use qp_parts::qp_parts;
#[path = "../examples/double_integrator_mpc.rs"]
#[allow(dead_code)]
mod double_integrator_mpc;
#[path = "../examples/oscillating_masses.rs"]
#[allow(dead_code)]
mod oscillating_masses;
#[path = "../examples/pendulum_mpc.rs"]
#[allow(dead_code)]
mod pendulum_mpc;
#[path = "../examples/quadrotor.rs"]
#[allow(dead_code)]
mod quadrotor;

use double_integrator_mpc::{DoubleIntegrator, DoubleIntegratorMpc};
use oscillating_masses::{Masses, MassesMpc};
use pendulum_mpc::PendulumMpc;
use quadrotor::{Quadrotor, QuadrotorMpc};

/// splitmix64, uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[derive(Default, Debug)]
struct Tally {
    solved: usize,
    infeasible: usize,
    other: usize,
}

impl Tally {
    fn add(&mut self, s: MpcStatus) {
        match s {
            MpcStatus::Solved => self.solved += 1,
            MpcStatus::Infeasible => self.infeasible += 1,
            _ => self.other += 1,
        }
    }
}

fn lin<const N: usize>(a: &[f64], b: &[f64], x: &[f64; N], u: &[f64]) -> [f64; N] {
    let m = u.len();
    let mut n = [0.0; N];
    for i in 0..N {
        for j in 0..N {
            n[i] += a[i * N + j] * x[j];
        }
        for j in 0..m {
            n[i] += b[i * m + j] * u[j];
        }
    }
    n
}

/// Runs `runs` closed loops of `steps` steps from seeded initial states drawn by `init`.
macro_rules! monte_carlo {
    ($ctrl:ty, $plant:ty, $runs:expr, $steps:expr, $init:expr, $x_min:expr, $x_max:expr) => {{
        monte_carlo!($ctrl, $plant, $runs, $steps, $init, $x_min, $x_max, |_x: &[f64]| {})
    }};
    ($ctrl:ty, $plant:ty, $runs:expr, $steps:expr, $init:expr, $x_min:expr, $x_max:expr, $on_infeasible:expr) => {{
        type P = $plant;
        const NX: usize = P::NX;
        let x_min: [f64; NX] = $x_min;
        let x_max: [f64; NX] = $x_max;
        let mut tally = Tally::default();
        let mut rng = Rng(2026);
        for run in 0..$runs {
            let mut ctrl = <$ctrl>::new();
            let mut x: [f64; NX] = $init(&mut rng);
            for k in 0..$steps {
                let s = ctrl.step(&x).unwrap_or_else(|e| panic!("run {run} step {k}: {e}"));
                tally.add(s.status);
                if s.status == MpcStatus::Infeasible {
                    $on_infeasible(&x[..]);
                }
                for (j, u) in s.u.iter().enumerate() {
                    assert!(
                        *u >= P::U_MIN[j] && *u <= P::U_MAX[j],
                        "run {run} step {k}: input {j} = {u} outside its bounds ({:?})",
                        s.status
                    );
                }
                let next = lin::<NX>(&P::A, &P::B, &x, &s.u);
                if s.status == MpcStatus::Solved {
                    for i in 0..NX {
                        let tol = 1e-6 * (1.0 + next[i].abs());
                        assert!(
                            next[i] >= x_min[i] - tol && next[i] <= x_max[i] + tol,
                            "run {run} step {k}: state {i} = {} outside its bounds after a solved step",
                            next[i]
                        );
                    }
                }
                assert!(next.iter().all(|v| v.is_finite()));
                x = next;
            }
        }
        println!("{}: {:?}", stringify!($plant), tally);
        tally
    }};
}

const NONE: f64 = 1e30;

#[test]
fn double_integrator_1000_initial_states() {
    let t = monte_carlo!(
        DoubleIntegratorMpc,
        DoubleIntegrator,
        1000,
        40,
        |r: &mut Rng| [10.0 * r.next(), 3.0 * r.next()],
        [-NONE; 2],
        [NONE; 2]
    );
    assert_eq!(t.solved, 40_000);
}

/// An independent check of an `Infeasible` status: clarabel on the same QP data says so too.
fn clarabel_agrees_infeasible(x: &[f64]) {
    use mpc::qp::clarabel::ClarabelQp;
    use mpc::qp::{QpSettings, QpSolver, QpStatus, QpStep};
    type P = Masses;
    let (ineq, eq, bnd) = qp_parts::<P>();
    let aff = |m: &[f64], c: &[f64], rows: usize| -> Vec<f64> {
        (0..rows)
            .map(|i| (0..P::NP).map(|j| m[i * P::NP + j] * x[j]).sum::<f64>() + c[i])
            .collect()
    };
    let f = aff(&P::__MPC_F_P, &P::__MPC_F0, P::N_VAR);
    let v = aff(ineq.v_p, ineq.v0, P::N_INEQ);
    let step = QpStep::new(&f).ineq(&v).bounds(bnd.lb, bnd.ub);
    let mut qp = ClarabelQp::new(
        P::QP_DIMS,
        &P::H,
        eq.g,
        ineq.w,
        &step,
        QpSettings::clarabel(),
    )
    .unwrap();
    let mut z = vec![0.0; P::N_VAR];
    let info = qp.solve(&step, &mut z).unwrap();
    assert_eq!(
        info.status,
        QpStatus::PrimalInfeasible,
        "dense solver said infeasible at {x:?}"
    );
}

#[test]
fn oscillating_masses_1000_initial_states() {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| {
            let t = monte_carlo!(
                MassesMpc,
                Masses,
                1000,
                8,
                |r: &mut Rng| core::array::from_fn(|_| 2.0 * r.next()),
                [-4.0; 12],
                [4.0; 12],
                clarabel_agrees_infeasible
            );
            assert!(t.solved > 7_900, "{t:?}");
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn quadrotor_1000_initial_states() {
    let pi6 = core::f64::consts::PI / 6.0;
    let mut lo = [-NONE; 12];
    let mut hi = [NONE; 12];
    (lo[0], lo[1], lo[5], hi[0], hi[1]) = (-pi6, -pi6, -1.0, pi6, pi6);
    let t = monte_carlo!(
        QuadrotorMpc,
        Quadrotor,
        1000,
        15,
        |r: &mut Rng| {
            let mut x = [0.0; 12];
            x[0] = 0.3 * r.next();
            x[1] = 0.3 * r.next();
            x[2] = r.next();
            x[5] = 0.5 * r.next();
            x
        },
        lo,
        hi
    );
    assert!(t.solved > 14_000, "{t:?}");
}

#[test]
fn pendulum_1000_initial_states_on_the_nonlinear_plant() {
    // The plant is the nonlinear pendulum (RK4); bounds checked on the input only.
    let f = |x: [f64; 2], u: f64| [x[1], -9.81 * x[0].sin() + u];
    let pi = core::f64::consts::PI;
    let mut rng = Rng(7);
    let mut tally = Tally::default();
    let mut recovered = 0;
    for run in 0..1000 {
        let mut c = PendulumMpc::new();
        let mut x = [pi + 0.25 * rng.next(), 0.6 * rng.next()];
        for k in 0..80 {
            let s = c
                .step(&x)
                .unwrap_or_else(|e| panic!("run {run} step {k}: {e}"));
            tally.add(s.status);
            let u = s.u[0];
            assert!(u.abs() <= 4.0, "run {run} step {k}: u = {u}");
            let h = 0.005;
            for _ in 0..10 {
                let k1 = f(x, u);
                let k2 = f([x[0] + h / 2.0 * k1[0], x[1] + h / 2.0 * k1[1]], u);
                let k3 = f([x[0] + h / 2.0 * k2[0], x[1] + h / 2.0 * k2[1]], u);
                let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]], u);
                x[0] += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
                x[1] += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
            }
            assert!(x.iter().all(|v| v.is_finite()));
        }
        if (x[0] - pi).abs() < 1e-3 && x[1].abs() < 1e-3 {
            recovered += 1;
        }
    }
    println!("pendulum: {tally:?}, {recovered} of 1000 balanced");
    assert_eq!(tally.solved, 80_000);
    assert!(recovered > 900, "{recovered}");
}
