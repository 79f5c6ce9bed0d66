//! Swing-up of the pendulum (2.150), θ̈ = −(g/l) sin θ + u/(ml²), from hanging (θ = 0) to
//! upright (θ = π) with the torque limited to |u| ≤ U_MAX, well below the unconstrained
//! feedback-linearising law's peak — by the MPC on the exactly linear normal form
//! (`#[normal_form_mpc]`: the double integrator θ̈ = v, the limits mapped onto v at every step).
//! Beside it, the same loop with (i) the FL law (2.152) clipped to the limits and (ii) the
//! stacked linear MPC on the Jacobian linearisation at upright. Plant: RK4, input held over each
//! sample. Writes target/plots/fl_mpc_pendulum.svg and prints one `flmpc …` line.
//!
//!     cargo run --release --example fl_mpc_pendulum

use mpc::SVector;
use mpc::controller::normal_form::LaterStages;
use std::time::Instant;
#[path = "common/mod.rs"]
mod common;

const U_MAX: f64 = 8.0;
const TS: f64 = 0.05;
const STEPS: usize = 160;
const PI: f64 = core::f64::consts::PI;
/// The declared weights (the cost of every loop is measured with them).
const Q: [f64; 2] = [10.0, 1.0];
const R: f64 = 0.01;

/// m = l = 1, g = 9.81 (2.150): mgl = 9.81 N·m of gravity torque against |u| ≤ 8. The law's outer
/// loop has the gentle poles (−1, −1.5): unconstrained it swings up smoothly (peak ≈ 9.3 N·m, the
/// gravity compensation near horizontal), clipped to 8 N·m it cannot build the momentum to pass
/// horizontal and falls back. (With faster poles, e.g. (−2, −3), the clipped law saturates from
/// the start, which is nearly bang-bang, and does reach upright at this limit; below ≈ 7.2 N·m a
/// swing-up needs pumping, which none of the three controllers does; above mgl the clipped law
/// can always compensate gravity.)
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [PI, 0.0],
    poles = [-1.0, -1.5],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.05, horizon = 20,
    q = [10.0, 1.0], r = [0.01],
    u_min = [-8.0], u_max = [8.0],
    y_ref = [PI],
)]
#[mpc::linear_mpc(
    sample_time = 0.05, horizon = 20,
    q = diag(10.0, 1.0), r = [[0.01]], terminal = riccati,
    u_min = [-8.0], u_max = [8.0],
)]
pub struct Pendulum;

fn rk4(x: SVector<f64, 2>, u: f64) -> SVector<f64, 2> {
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

/// One closed loop: the controller maps x to u; returns the log, the cost, the largest
/// violation of the limits, the final error and the mean step time (µs).
struct Run {
    th: Vec<f64>,
    u: Vec<f64>,
    top: f64,
    cost: f64,
    violation: f64,
    final_error: f64,
    step_us: f64,
}

fn run(mut ctrl: impl FnMut(&SVector<f64, 2>) -> f64) -> Run {
    let p = Pendulum;
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let (mut th, mut us) = (Vec::new(), Vec::new());
    let (mut cost, mut violation, mut time) = (0.0, 0.0_f64, 0.0);
    for _ in 0..STEPS {
        let t0 = Instant::now();
        let u = ctrl(&x);
        time += t0.elapsed().as_secs_f64();
        // Cost with the declared weights: (z − z_r)ᵀQ(z − z_r) + R v², v = a(x)u + b(x).
        let z = p.normal_form(&x);
        let v = p.decoupling_matrix(&x)[(0, 0)] * u + p.lie_f_r(&x)[0];
        cost += Q[0] * (z[0] - PI).powi(2) + Q[1] * z[1].powi(2) + R * v * v;
        violation = violation.max(u.abs() - U_MAX);
        th.push(x[0]);
        us.push(u);
        x = rk4(x, u);
    }
    Run {
        top: th.iter().fold(f64::NEG_INFINITY, |a, &t| a.max(t)),
        th,
        u: us,
        cost,
        violation: violation.max(0.0),
        final_error: ((x[0] - PI).powi(2) + x[1].powi(2)).sqrt(),
        step_us: time / STEPS as f64 * 1e6,
    }
}

fn main() {
    let p = Pendulum;
    let y_ref = Pendulum::constant_reference(&SVector::<f64, 1>::new(PI));
    let peak = {
        // The unconstrained law's peak over the same swing-up.
        let r = run(|x| p.control(x, &y_ref).unwrap()[0]);
        r.u.iter().fold(0.0_f64, |a, u| a.max(u.abs()))
    };
    let mut runs = Vec::new();
    for later in [LaterStages::Frozen, LaterStages::Predicted] {
        let mut c = PendulumNfMpc::<f64>::new();
        c.set_later_stages(later);
        runs.push(run(|x| c.step(&p, x).expect("finite state").u[0]));
    }
    let clipped = run(|x| p.control(x, &y_ref).unwrap()[0].clamp(-U_MAX, U_MAX));
    let mut lin = PendulumMpc::new();
    let linear = run(|x| lin.step(&[x[0], x[1]]).expect("finite state").u[0]);
    println!("unconstrained FL law peak |u| = {peak:.2} N·m; limit |u| ≤ {U_MAX}");
    for (name, r) in [
        ("normal-form MPC, frozen", &runs[0]),
        ("normal-form MPC, predicted", &runs[1]),
        ("clipped FL law", &clipped),
        ("linear MPC (Jacobian at upright)", &linear),
    ] {
        println!(
            "  {name:<34} final error {:9.2e}  largest θ {:5.2}  cost {:10.2}  max violation {:.1e}  step {:6.1} µs",
            r.final_error, r.top, r.cost, r.violation, r.step_us
        );
    }
    let best = if runs[1].cost <= runs[0].cost { 1 } else { 0 };
    println!(
        "later stages: {} does better (cost {:.4} vs {:.4})",
        ["frozen", "predicted"][best],
        runs[best].cost,
        runs[1 - best].cost
    );
    let ours = &runs[best];
    println!(
        "flmpc example=fl_mpc_pendulum max_violation={} final_error={:.3e} cost={:.3} cost_clipped_fl={:.3} cost_linear_mpc={:.3} step_us={:.2} step_us_linear_mpc={:.2}",
        ours.violation,
        ours.final_error,
        ours.cost,
        clipped.cost,
        linear.cost,
        ours.step_us,
        linear.step_us
    );
    let mut log = common::plot::Log::default();
    for k in 0..STEPS {
        log.push(
            k as f64 * TS,
            &[ours.th[k], clipped.th[k], linear.th[k]],
            &[ours.u[k], clipped.u[k], linear.u[k]],
        );
    }
    log.write(
        "fl_mpc_pendulum",
        "Pendulum swing-up, |u| ≤ 8 N·m: normal-form MPC vs clipped FL vs linear MPC",
        (
            &[
                "θ normal-form MPC [rad]",
                "θ clipped FL [rad]",
                "θ linear MPC [rad]",
            ],
            &[("θ_ref = π", PI)],
        ),
        (
            &[
                "u normal-form MPC [N·m]",
                "u clipped FL [N·m]",
                "u linear MPC [N·m]",
            ],
            &[("u_min", -U_MAX), ("u_max", U_MAX)],
        ),
    );
    assert_eq!(ours.violation, 0.0, "the applied input left its bounds");
}
