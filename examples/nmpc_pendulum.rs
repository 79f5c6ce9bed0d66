//! Swing-up of the pendulum (2.150), θ̈ = −(g/l) sin θ + u/(ml²), m = l = 1, g = 9.81, from
//! hanging (θ = 0) to upright (θ = π) under the torque limit |u| ≤ 5 N·m — half of mgl, so the
//! pendulum must be pumped — by the nonlinear MPC (`#[nonlinear_mpc]`, real-time iterations:
//! one SQP iteration per sample, split into `prepare` before the measurement and `feedback`
//! after it). Beside it, the same loop with the stacked linear MPC (Jacobian at upright) and the
//! MPC on the exact normal form. Plant: RK4 with 10 substeps per sample (the prediction uses M = 2).
//! Writes target/plots/nmpc_pendulum.svg and prints one `nmpc …` line; `converged=yes` when
//! the closed loop ends within 1e-2 of upright at rest.
//!
//!     cargo run --release -p mpc-examples --example nmpc_pendulum

use mpc::SVector;
use std::time::Instant;
#[path = "common/mod.rs"]
mod common;

const U_MAX: f64 = 5.0;
const TS: f64 = 0.05;
const STEPS: usize = 200;
const PI: f64 = core::f64::consts::PI;
const Q: [f64; 2] = [10.0, 1.0];
const R: f64 = 0.05;

#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [PI, 0.0],
    poles = [-1.0, -1.5],
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 40, substeps = 2,
    q = [10.0, 1.0], r = [0.05], terminal = riccati,
    u_min = [-5.0], u_max = [5.0],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 40,
    q = [10.0, 1.0], r = [0.05],
    u_min = [-5.0], u_max = [5.0],
    y_ref = [PI],
)]
#[mpc::linear_mpc(
    sample_time = 0.05, horizon = 40,
    q = diag(10.0, 1.0), r = [[0.05]], terminal = riccati,
    u_min = [-5.0], u_max = [5.0],
)]
pub struct Pendulum;

fn plant(x: SVector<f64, 2>, u: f64) -> SVector<f64, 2> {
    let p = Pendulum;
    let u = SVector::<f64, 1>::new(u);
    let h = TS / 10.0;
    let mut x = x;
    for _ in 0..10 {
        let k1 = p.dynamics(&x, &u);
        let k2 = p.dynamics(&(x + k1 * (h / 2.0)), &u);
        let k3 = p.dynamics(&(x + k2 * (h / 2.0)), &u);
        let k4 = p.dynamics(&(x + k3 * h), &u);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

struct Run {
    th: Vec<f64>,
    u: Vec<f64>,
    cost: f64,
    violation: f64,
    final_error: f64,
}

/// One closed loop from hanging; the controller maps x to u.
fn run(mut ctrl: impl FnMut(&SVector<f64, 2>) -> f64) -> Run {
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let (mut th, mut us) = (Vec::new(), Vec::new());
    let (mut cost, mut violation) = (0.0, 0.0_f64);
    for _ in 0..STEPS {
        let u = ctrl(&x);
        cost += Q[0] * (x[0] - PI).powi(2) + Q[1] * x[1].powi(2) + R * u * u;
        violation = violation.max(u.abs() - U_MAX);
        th.push(x[0]);
        us.push(u);
        x = plant(x, u);
    }
    Run {
        th,
        u: us,
        cost,
        violation: violation.max(0.0),
        final_error: ((x[0] - PI).powi(2) + x[1].powi(2)).sqrt(),
    }
}

fn main() {
    let p = Pendulum;
    let mut c = PendulumNmpc::<f64>::new(Pendulum);
    let (mut prep, mut fb, mut statuses) = (0.0, 0.0, 0usize);
    let ours = run(|x| {
        let t0 = Instant::now();
        c.prepare().expect("finite prediction");
        let t1 = Instant::now();
        let s = c.feedback(x).expect("finite state");
        let t2 = Instant::now();
        prep += (t1 - t0).as_secs_f64();
        fb += (t2 - t1).as_secs_f64();
        statuses += usize::from(!s.info.status.is_ok());
        s.u[0]
    });
    let (prep_us, feedback_us) = (prep / STEPS as f64 * 1e6, fb / STEPS as f64 * 1e6);
    let mut lin = PendulumMpc::new();
    let linear = run(|x| lin.step(&[x[0], x[1]]).expect("finite state").u[0]);
    let mut nf = PendulumNfMpc::<f64>::new();
    let fl = run(|x| nf.step(&p, x).expect("finite state").u[0]);
    for (name, r) in [
        ("nonlinear MPC (RTI)", &ours),
        ("linear MPC", &linear),
        ("normal-form MPC", &fl),
    ] {
        println!(
            "  {name:<22} final error {:9.2e}  cost {:10.2}  max violation {:.1e}",
            r.final_error, r.cost, r.violation
        );
    }
    println!("  RTI steps whose QP failed: {statuses}");
    println!(
        "nmpc example=nmpc_pendulum converged={} max_violation={:.1e} final_error={:.3e} cost={:.3} rti_step_us={:.2} prep_us={:.2} feedback_us={:.2} cost_linear_mpc={:.3} cost_fl_mpc={:.3}",
        if ours.final_error < 1e-2 { "yes" } else { "no" },
        ours.violation,
        ours.final_error,
        ours.cost,
        prep_us + feedback_us,
        prep_us,
        feedback_us,
        linear.cost,
        fl.cost
    );
    let mut log = common::plot::Log::default();
    for k in 0..STEPS {
        log.push(
            k as f64 * TS,
            &[ours.th[k], linear.th[k], fl.th[k]],
            &[ours.u[k], linear.u[k], fl.u[k]],
        );
    }
    log.write(
        "nmpc_pendulum",
        "Pendulum swing-up, |u| ≤ 5 N·m: nonlinear MPC (RTI) vs linear MPC vs normal-form MPC",
        (
            &[
                "θ nonlinear MPC [rad]",
                "θ linear MPC [rad]",
                "θ normal-form MPC [rad]",
            ],
            &[("θ_ref = π", PI)],
        ),
        (
            &[
                "u nonlinear MPC [N·m]",
                "u linear MPC [N·m]",
                "u normal-form MPC [N·m]",
            ],
            &[("u_min", -U_MAX), ("u_max", U_MAX)],
        ),
    );
    assert_eq!(ours.violation, 0.0, "the applied input left its bounds");
}
