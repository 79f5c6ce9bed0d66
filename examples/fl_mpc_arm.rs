//! The two-link arm (2.154) (m1 = 1, m2 = 0.8 kg, l1 = 0.6, l2 = 0.4 m; the fixture's model of
//! `two_link_arm`, parameters substituted) tracking a fast joint trajectory under motor limits
//! |τ1| ≤ TAU_MAX[0], |τ2| ≤ TAU_MAX[1], well below the unconstrained feedback-linearising law's
//! peaks — by the MPC on the exactly linear normal form (`#[normal_form_mpc]`: per joint the
//! double integrator q̈_i = v_i, the torque limits mapped onto v at every step). Beside it, the
//! same loop with (i) the FL law (2.158) clipped to the limits and (ii) the stacked linear MPC on
//! the Jacobian linearisation at the middle of the trajectory, given the reference state and its
//! inverse-dynamics torque every step. Plant: RK4, input held over each sample. Writes
//! target/plots/fl_mpc_arm.svg and prints one `flmpc …` line.
//!
//!     cargo run --release --example fl_mpc_arm

use mpc::{SMatrix, SVector};
use std::time::Instant;
#[path = "common/mod.rs"]
mod common;

const TS: f64 = 0.02;
const STEPS: usize = 250;
/// Motor limits (N·m).
const TAU_MAX: [f64; 2] = [12.0, 2.5];
/// The declared weights on z = (q1, q̇1, q2, q̇2) and on v = q̈ (the cost of every loop is
/// measured with them).
const Q: [f64; 4] = [100.0, 1.0, 100.0, 1.0];
const R: [f64; 2] = [1e-3, 1e-3];

#[mpc::control_affine(
    state = [q1, q2, v1, v2], input = [t1, t2],
    f = [ v1,
 v2,
 -(-18*(0.6)*cos(q2) - 12*(0.4))*((9.81)*(0.4)*(0.8)*cos(q1 + q2)/2 + (0.6)*(0.4)*(0.8)*v1.powi(2)*sin(q2)/2)/(4*(0.6).powi(2)*(0.4)*(1.0) - 9*(0.6).powi(2)*(0.4)*(0.8)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.4)*(0.8)) - 12*((9.81)*(0.4)*(0.8)*cos(q1 + q2)/2 + (9.81)*((0.6)*(1.0)/2 + (0.6)*(0.8))*cos(q1) - (0.6)*(0.4)*(0.8)*v1*v2*sin(q2)/2 - (0.6)*(0.4)*(0.8)*v2*(v1 + v2)*sin(q2)/2)/(4*(0.6).powi(2)*(1.0) - 9*(0.6).powi(2)*(0.8)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.8)),
 -(-18*(0.6)*cos(q2) - 12*(0.4))*((9.81)*(0.4)*(0.8)*cos(q1 + q2)/2 + (9.81)*((0.6)*(1.0)/2 + (0.6)*(0.8))*cos(q1) - (0.6)*(0.4)*(0.8)*v1*v2*sin(q2)/2 - (0.6)*(0.4)*(0.8)*v2*(v1 + v2)*sin(q2)/2)/(4*(0.6).powi(2)*(0.4)*(1.0) - 9*(0.6).powi(2)*(0.4)*(0.8)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.4)*(0.8)) - ((9.81)*(0.4)*(0.8)*cos(q1 + q2)/2 + (0.6)*(0.4)*(0.8)*v1.powi(2)*sin(q2)/2)*(12*(0.6).powi(2)*(1.0) + 36*(0.6).powi(2)*(0.8) + 36*(0.6)*(0.4)*(0.8)*cos(q2) + 12*(0.4).powi(2)*(0.8))/(4*(0.6).powi(2)*(0.4).powi(2)*(1.0)*(0.8) - 9*(0.6).powi(2)*(0.4).powi(2)*(0.8).powi(2)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.4).powi(2)*(0.8).powi(2)) ],
    g = [[0, 0],
 [0, 0],
 [12/(4*(0.6).powi(2)*(1.0) - 9*(0.6).powi(2)*(0.8)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.8)), (-18*(0.6)*cos(q2) - 12*(0.4))/(4*(0.6).powi(2)*(0.4)*(1.0) - 9*(0.6).powi(2)*(0.4)*(0.8)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.4)*(0.8))],
 [(-18*(0.6)*cos(q2) - 12*(0.4))/(4*(0.6).powi(2)*(0.4)*(1.0) - 9*(0.6).powi(2)*(0.4)*(0.8)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.4)*(0.8)), (12*(0.6).powi(2)*(1.0) + 36*(0.6).powi(2)*(0.8) + 36*(0.6)*(0.4)*(0.8)*cos(q2) + 12*(0.4).powi(2)*(0.8))/(4*(0.6).powi(2)*(0.4).powi(2)*(1.0)*(0.8) - 9*(0.6).powi(2)*(0.4).powi(2)*(0.8).powi(2)*cos(q2).powi(2) + 12*(0.6).powi(2)*(0.4).powi(2)*(0.8).powi(2))] ],
    output = [q1, q2],
    operating_point = [0.0, -0.5, 0.0, 0.0],
    operating_input = [9.029253589143115, 1.3774535891431268], // holds x* (the linear MPC is linearised there)
    poles = [-6.0, -8.0],
)]
#[mpc::normal_form_mpc(
    sample_time = 0.02, horizon = 15,
    q = [100.0, 1.0, 100.0, 1.0], r = [1e-3, 1e-3],
    u_min = [-12.0, -2.5], u_max = [12.0, 2.5],
    later_stages = predicted,
)]
#[mpc::linear_mpc(
    sample_time = 0.02, horizon = 15,
    q = diag(100.0, 100.0, 1.0, 1.0), r = diag(1e-3, 1e-3), terminal = riccati,
    u_min = [-12.0, -2.5], u_max = [12.0, 2.5],
    tracking = true,
)]
pub struct Arm;

/// The joint reference and its first two derivatives at t (rows: joints; columns: q, q̇, q̈):
/// a fast sweep, 1.2 rad at 1.5 rad/s on the shoulder, 0.8 rad at 2.5 rad/s on the elbow.
fn reference(t: f64) -> SMatrix<f64, 2, 3> {
    let (w1, w2) = (1.5, 2.5);
    SMatrix::<f64, 2, 3>::new(
        1.2 * (w1 * t).sin(),
        1.2 * w1 * (w1 * t).cos(),
        -1.2 * w1 * w1 * (w1 * t).sin(),
        -0.5 + 0.8 * (w2 * t).sin(),
        0.8 * w2 * (w2 * t).cos(),
        -0.8 * w2 * w2 * (w2 * t).sin(),
    )
}

fn rk4(x: SVector<f64, 4>, u: SVector<f64, 2>) -> SVector<f64, 4> {
    let p = Arm;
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

/// One closed loop (the controller maps (t, x) to τ).
struct Run {
    q: Vec<[f64; 2]>,
    u: Vec<[f64; 2]>,
    cost: f64,
    violation: f64,
    final_error: f64,
    rms_error: f64,
    step_us: f64,
}

fn run(mut ctrl: impl FnMut(f64, &SVector<f64, 4>) -> [f64; 2]) -> Run {
    let p = Arm;
    let mut x = SVector::<f64, 4>::new(0.0, -0.5, 0.0, 0.0);
    let (mut qs, mut us) = (Vec::new(), Vec::new());
    let (mut cost, mut violation, mut time, mut sq) = (0.0, 0.0_f64, 0.0, 0.0);
    for k in 0..STEPS {
        let t = k as f64 * TS;
        let t0 = Instant::now();
        let u = ctrl(t, &x);
        time += t0.elapsed().as_secs_f64();
        // Cost with the declared weights: (z − z_r)ᵀQ(z − z_r) + (v − v_r)ᵀR(v − v_r), v = A(x)u + b(x).
        let r = reference(t);
        let z = p.normal_form(&x);
        let v = p.decoupling_matrix(&x) * SVector::<f64, 2>::new(u[0], u[1]) + p.lie_f_r(&x);
        let zr = [r[(0, 0)], r[(0, 1)], r[(1, 0)], r[(1, 1)]];
        for i in 0..4 {
            cost += Q[i] * (z[i] - zr[i]).powi(2);
        }
        for j in 0..2 {
            cost += R[j] * (v[j] - r[(j, 2)]).powi(2);
            violation = violation.max(u[j].abs() - TAU_MAX[j]);
        }
        sq += (x[0] - r[(0, 0)]).powi(2) + (x[1] - r[(1, 0)]).powi(2);
        qs.push([x[0], x[1]]);
        us.push(u);
        x = rk4(x, SVector::<f64, 2>::new(u[0], u[1]));
    }
    let r = reference(STEPS as f64 * TS);
    Run {
        q: qs,
        u: us,
        cost,
        violation: violation.max(0.0),
        final_error: ((x[0] - r[(0, 0)]).powi(2) + (x[1] - r[(1, 0)]).powi(2)).sqrt(),
        rms_error: (sq / STEPS as f64).sqrt(),
        step_us: time / STEPS as f64 * 1e6,
    }
}

fn main() {
    let p = Arm;
    let peak = {
        let r = run(|t, x| {
            let u = p.control(x, &reference(t)).expect("M(q) is never singular");
            [u[0], u[1]]
        });
        [0, 1].map(|j| r.u.iter().fold(0.0_f64, |a, u| a.max(u[j].abs())))
    };
    let mut c = ArmNfMpc::<f64>::new();
    let ours = run(|t, x| {
        c.set_reference(&reference(t)).expect("finite reference");
        c.step(&p, x).expect("finite state").u
    });
    let clipped = run(|t, x| {
        let u = p.control(x, &reference(t)).expect("M(q) is never singular");
        [0, 1].map(|j| u[j].clamp(-TAU_MAX[j], TAU_MAX[j]))
    });
    let mut lin = ArmMpc::new();
    let linear = run(|t, x| {
        let r = reference(t);
        let xr = SVector::<f64, 4>::new(r[(0, 0)], r[(1, 0)], r[(0, 1)], r[(1, 1)]);
        let ur = p
            .linearizing_control(&xr, &SVector::<f64, 2>::new(r[(0, 2)], r[(1, 2)]))
            .expect("M(q) is never singular");
        lin.set_reference(&[xr[0], xr[1], xr[2], xr[3]], &[ur[0], ur[1]])
            .expect("finite reference");
        lin.step(&[x[0], x[1], x[2], x[3]]).expect("finite state").u
    });
    println!(
        "unconstrained FL law peaks |τ1| = {:.2}, |τ2| = {:.2} N·m; limits {:?}",
        peak[0], peak[1], TAU_MAX
    );
    for (name, r) in [
        ("normal-form MPC (predicted)", &ours),
        ("clipped FL law", &clipped),
        ("linear MPC (Jacobian at q = (0, −0.5))", &linear),
    ] {
        println!(
            "  {name:<40} rms error {:9.3e}  final error {:9.3e}  cost {:10.3}  max violation {:.1e}  step {:6.2} µs",
            r.rms_error, r.final_error, r.cost, r.violation, r.step_us
        );
    }
    println!(
        "flmpc example=fl_mpc_arm max_violation={} final_error={:.3e} cost={:.3} cost_clipped_fl={:.3} cost_linear_mpc={:.3} step_us={:.2} step_us_linear_mpc={:.2}",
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
        let r = reference(k as f64 * TS);
        log.push(
            k as f64 * TS,
            &[
                ours.q[k][0],
                ours.q[k][1],
                clipped.q[k][0],
                clipped.q[k][1],
                linear.q[k][0],
                linear.q[k][1],
            ],
            &[
                ours.u[k][0],
                ours.u[k][1],
                clipped.u[k][0],
                clipped.u[k][1],
                linear.u[k][0],
                linear.u[k][1],
            ],
        );
        log.push_reference(&[r[(0, 0)], r[(1, 0)]]);
    }
    log.write(
        "fl_mpc_arm",
        "Two-link arm tracking, |τ| ≤ (12, 2.5) N·m: normal-form MPC vs clipped FL vs linear MPC",
        (
            &[
                "q1 normal-form MPC [rad]",
                "q2 normal-form MPC [rad]",
                "q1 clipped FL [rad]",
                "q2 clipped FL [rad]",
                "q1 linear MPC [rad]",
                "q2 linear MPC [rad]",
            ],
            &[],
        ),
        (
            &[
                "τ1 normal-form MPC [N·m]",
                "τ2 normal-form MPC [N·m]",
                "τ1 clipped FL [N·m]",
                "τ2 clipped FL [N·m]",
                "τ1 linear MPC [N·m]",
                "τ2 linear MPC [N·m]",
            ],
            &[
                ("τ1_min [N·m]", -TAU_MAX[0]),
                ("τ1_max [N·m]", TAU_MAX[0]),
                ("τ2_min [N·m]", -TAU_MAX[1]),
                ("τ2_max [N·m]", TAU_MAX[1]),
            ],
        ),
    );
    assert_eq!(ours.violation, 0.0, "the applied input left its bounds");
}
