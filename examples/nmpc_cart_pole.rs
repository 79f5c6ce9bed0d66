//! Swing-up of a cart-pole (θ = 0 hanging, π upright; cart mass 1 kg, pole 0.2 kg at 0.5 m)
//! with the force limited to |F| ≤ 8 N and the cart confined to the track |p| ≤ 0.5 m (a
//! state bound on every predicted stage), by the nonlinear MPC (`#[nonlinear_mpc]`, real-time
//! iterations). Beside it the stacked linear MPC (Jacobian at upright, same bounds).
//! Plant: RK4 with 10 substeps per sample (the prediction uses M = 2).
//! Writes target/plots/nmpc_cart_pole.svg and prints one `nmpc …` line (`converged=yes` when
//! the loop ends within 1e-2 of upright at rest at the centre; no FL-MPC here: the output p
//! has unstable zero dynamics), and one for the same controller with the track bound soft
//! (`soft_penalty`).
//!
//! Why some hard-bound RTI steps report `QpFailed(PrimalInfeasible)` (7 of 200): while the cart
//! brakes at full force towards −0.5 m, the plan rides the track bound with the force saturated
//! on the stages before it; the measured state then differs from the predicted x̄_0 by the
//! plant/prediction mismatch (10 vs 2 RK4 substeps, ~1e-7 m), and no force within 8 N keeps
//! the linearised bound: the QP is infeasible, and the step applies the guess's first input
//! (full braking, what a solution would apply too). With the plant equal to the prediction
//! (2 substeps) no step fails. The soft track bound removes the failures: every step is
//! solved, the largest slack is the ~1e-7 m the hard loop exceeds the track by as well.
//!
//!     cargo run --release -p mpc-examples --example nmpc_cart_pole

use mpc::SVector;
use std::time::Instant;
#[path = "common/mod.rs"]
mod common;

const U_MAX: f64 = 8.0;
const TRACK: f64 = 0.5;
const TS: f64 = 0.05;
const STEPS: usize = 200;
const PI: f64 = core::f64::consts::PI;
const Q: [f64; 4] = [5.0, 10.0, 0.1, 0.1];
const R: f64 = 0.01;

#[mpc::control_affine(
    state = [p, th, v, om], input = [f_u],
    f = [v, om,
         (0.2 * th.sin() * (0.5 * om.powi(2) + 9.81 * th.cos())) / (1.0 + 0.2 * th.sin().powi(2)),
         (-0.2 * 0.5 * om.powi(2) * th.cos() * th.sin() - 1.2 * 9.81 * th.sin()) / (0.5 * (1.0 + 0.2 * th.sin().powi(2)))],
    g = [0.0, 0.0, 1.0 / (1.0 + 0.2 * th.sin().powi(2)), -th.cos() / (0.5 * (1.0 + 0.2 * th.sin().powi(2)))],
    output = [p],
    operating_point = [0.0, PI, 0.0, 0.0],
    allow_non_minimum_phase = true,
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 40, substeps = 2,
    q = [5.0, 10.0, 0.1, 0.1], r = [0.01], terminal = riccati,
    u_min = [-8.0], u_max = [8.0],
    x_min = [-0.5, -f64::INFINITY, -f64::INFINITY, -f64::INFINITY],
    x_max = [0.5, f64::INFINITY, f64::INFINITY, f64::INFINITY],
)]
#[mpc::linear_mpc(
    sample_time = 0.05, horizon = 40,
    q = diag(5.0, 10.0, 0.1, 0.1), r = [[0.01]], terminal = riccati,
    u_min = [-8.0], u_max = [8.0],
    x_min = [-0.5, -1e30, -1e30, -1e30], x_max = [0.5, 1e30, 1e30, 1e30],
)]
pub struct CartPole;

/// The same cart-pole and controller with the track bound soft.
#[mpc::control_affine(
    state = [p, th, v, om], input = [f_u],
    f = [v, om,
         (0.2 * th.sin() * (0.5 * om.powi(2) + 9.81 * th.cos())) / (1.0 + 0.2 * th.sin().powi(2)),
         (-0.2 * 0.5 * om.powi(2) * th.cos() * th.sin() - 1.2 * 9.81 * th.sin()) / (0.5 * (1.0 + 0.2 * th.sin().powi(2)))],
    g = [0.0, 0.0, 1.0 / (1.0 + 0.2 * th.sin().powi(2)), -th.cos() / (0.5 * (1.0 + 0.2 * th.sin().powi(2)))],
    output = [p],
    operating_point = [0.0, PI, 0.0, 0.0],
    allow_non_minimum_phase = true,
)]
#[mpc::nonlinear_mpc(
    sample_time = 0.05, horizon = 40, substeps = 2,
    q = [5.0, 10.0, 0.1, 0.1], r = [0.01], terminal = riccati,
    u_min = [-8.0], u_max = [8.0],
    x_min = [-0.5, -f64::INFINITY, -f64::INFINITY, -f64::INFINITY],
    x_max = [0.5, f64::INFINITY, f64::INFINITY, f64::INFINITY],
    soft_penalty = 1e4, soft_weight = 1e4,
)]
pub struct CartPoleSoft;

fn plant(x: SVector<f64, 4>, u: f64) -> SVector<f64, 4> {
    let c = CartPole;
    let u = SVector::<f64, 1>::new(u);
    let h = TS / 10.0;
    let mut x = x;
    for _ in 0..10 {
        let k1 = c.dynamics(&x, &u);
        let k2 = c.dynamics(&(x + k1 * (h / 2.0)), &u);
        let k3 = c.dynamics(&(x + k2 * (h / 2.0)), &u);
        let k4 = c.dynamics(&(x + k3 * h), &u);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

struct Run {
    p: Vec<f64>,
    th: Vec<f64>,
    u: Vec<f64>,
    cost: f64,
    violation: f64,
    final_error: f64,
}

fn run(mut ctrl: impl FnMut(&SVector<f64, 4>) -> f64) -> Run {
    let mut x = SVector::<f64, 4>::new(0.0, 0.0, 0.0, 0.0);
    let (mut ps, mut th, mut us) = (Vec::new(), Vec::new(), Vec::new());
    let (mut cost, mut violation) = (0.0, 0.0_f64);
    for _ in 0..STEPS {
        let u = ctrl(&x);
        let e = [x[0], x[1] - PI, x[2], x[3]];
        cost += (0..4).map(|i| Q[i] * e[i] * e[i]).sum::<f64>() + R * u * u;
        violation = violation.max(u.abs() - U_MAX);
        ps.push(x[0]);
        th.push(x[1]);
        us.push(u);
        x = plant(x, u);
        violation = violation.max(x[0].abs() - TRACK);
    }
    let e = [x[0], x[1] - PI, x[2], x[3]];
    Run {
        p: ps,
        th,
        u: us,
        cost,
        violation: violation.max(0.0),
        final_error: e.iter().map(|v| v * v).sum::<f64>().sqrt(),
    }
}

/// An RTI loop: the run, prep and feedback times (µs per step), failed steps, largest slack.
fn rti(
    mut prepare: impl FnMut() -> Result<(), mpc::controller::nonlinear::NmpcError>,
    mut feedback: impl FnMut(
        &SVector<f64, 4>,
    ) -> Result<
        mpc::controller::nonlinear::NmpcStep<f64, 1>,
        mpc::controller::nonlinear::NmpcError,
    >,
) -> (Run, f64, f64, usize, f64) {
    let (mut prep, mut fb, mut failed, mut slack) = (0.0, 0.0, 0usize, 0.0f64);
    let r = run(|x| {
        let t0 = Instant::now();
        prepare().expect("finite prediction");
        let t1 = Instant::now();
        let s = feedback(x).expect("finite state");
        let t2 = Instant::now();
        prep += (t1 - t0).as_secs_f64();
        fb += (t2 - t1).as_secs_f64();
        failed += usize::from(!s.info.status.is_ok());
        slack = slack.max(s.info.max_slack);
        s.u[0]
    });
    let per = 1e6 / STEPS as f64;
    (r, prep * per, fb * per, failed, slack)
}

fn main() {
    let c = std::cell::RefCell::new(CartPoleNmpc::<f64>::new(CartPole));
    let (ours, prep_us, feedback_us, failed, _) =
        rti(|| c.borrow_mut().prepare(), |x| c.borrow_mut().feedback(x));
    let cs = std::cell::RefCell::new(CartPoleSoftNmpc::<f64>::new(CartPoleSoft));
    let (soft, prep_soft, feedback_soft, failed_soft, max_slack) = rti(
        || cs.borrow_mut().prepare(),
        |x| cs.borrow_mut().feedback(x),
    );
    let mut lin = CartPoleMpc::new();
    let linear = run(|x| {
        lin.step(&[x[0], x[1], x[2], x[3]])
            .map(|s| s.u[0])
            .unwrap_or(0.0)
    });
    for (name, r) in [
        ("nonlinear MPC (RTI)", &ours),
        ("  soft track bound", &soft),
        ("linear MPC", &linear),
    ] {
        println!(
            "  {name:<22} final error {:9.2e}  cost {:10.2}  max violation (force, track) {:.1e}",
            r.final_error, r.cost, r.violation
        );
    }
    println!(
        "  RTI steps whose QP failed: {failed} (hard track bound), {failed_soft} (soft; largest slack {max_slack:.1e} m)"
    );
    println!(
        "nmpc example=nmpc_cart_pole converged={} max_violation={:.1e} final_error={:.3e} cost={:.3} rti_step_us={:.2} prep_us={:.2} feedback_us={:.2} cost_linear_mpc={:.3} cost_fl_mpc=n/a",
        if ours.final_error < 1e-2 { "yes" } else { "no" },
        ours.violation,
        ours.final_error,
        ours.cost,
        prep_us + feedback_us,
        prep_us,
        feedback_us,
        linear.cost
    );
    println!(
        "nmpc example=nmpc_cart_pole_soft converged={} max_violation={:.1e} final_error={:.3e} cost={:.3} rti_step_us={:.2} prep_us={:.2} feedback_us={:.2} cost_linear_mpc={:.3} cost_fl_mpc=n/a qp_failed={failed_soft} max_slack={max_slack:.1e}",
        if soft.final_error < 1e-2 { "yes" } else { "no" },
        soft.violation,
        soft.final_error,
        soft.cost,
        prep_soft + feedback_soft,
        prep_soft,
        feedback_soft,
        linear.cost
    );
    let mut log = common::plot::Log::default();
    for k in 0..STEPS {
        log.push(
            k as f64 * TS,
            &[ours.p[k], linear.p[k], ours.th[k], linear.th[k]],
            &[ours.u[k], linear.u[k]],
        );
    }
    log.write(
        "nmpc_cart_pole",
        "Cart-pole swing-up, |F| ≤ 8 N, |p| ≤ 0.5 m: nonlinear MPC (RTI) vs linear MPC",
        (
            &[
                "p nonlinear MPC [m]",
                "p linear MPC [m]",
                "θ nonlinear MPC [rad]",
                "θ linear MPC [rad]",
            ],
            &[
                ("track −0.5 [m]", -TRACK),
                ("track 0.5 [m]", TRACK),
                ("θ_ref = π [rad]", PI),
            ],
        ),
        (
            &["F nonlinear MPC [N]", "F linear MPC [N]"],
            &[("F_min", -U_MAX), ("F_max", U_MAX)],
        ),
    );
}
