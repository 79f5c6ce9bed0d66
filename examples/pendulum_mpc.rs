//! The seed's pendulum (2.150), θ̈ = −(g/l) sin θ + u/(ml²), balanced upright by MPC with the
//! torque limited to |u| ≤ 4 N·m — less than the mgl = 9.81 N·m gravity can demand — from a
//! state where the input saturates. The nonlinear model is declared once with
//! `#[control_affine]`; the stacked `#[linear_mpc]` receives it linearised by its exact Jacobians
//! at the upright operating point x* = (π, 0), discretised by the compile-time zero-order hold at
//! Ts = 0.05 s. The controller takes and returns absolute values (it subtracts x* itself). The
//! plant simulated here is the nonlinear pendulum (RK4, input held over each sample). Prints the
//! trajectory and checks every bound.
//!
//!     cargo run --release --example pendulum_mpc

use mpc::controller::MpcStatus;
#[path = "common/mod.rs"]
mod common;

const G: f64 = 9.81;
const L: f64 = 1.0;
const M: f64 = 1.0;
const TS: f64 = 0.05;

/// ẋ1 = x2, ẋ2 = −(g/l) sin x1 + u/(ml²) with m = 1 kg, l = 1 m, g = 9.81 m/s² (2.150); the MPC
/// is compiled from its linearisation at the upright equilibrium.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()],
    g = [0.0, 1.0],
    output = [x1],
    operating_point = [PI, 0.0],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(
    sample_time = 0.05,
    q = diag(10.0, 1.0),
    r = [[0.1]],
    terminal = riccati,
    horizon = 40,
    u_min = [-4.0],
    u_max = [4.0],
    self_check = true,
)]
pub struct Pendulum;

/// ẋ of the nonlinear pendulum (2.150).
fn f(x: [f64; 2], u: f64) -> [f64; 2] {
    [x[1], -(G / L) * x[0].sin() + u / (M * L * L)]
}

fn rk4(x: [f64; 2], u: f64, h: f64) -> [f64; 2] {
    let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
    let k1 = f(x, u);
    let k2 = f(add(x, k1, h / 2.0), u);
    let k3 = f(add(x, k2, h / 2.0), u);
    let k4 = f(add(x, k3, h), u);
    [
        x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}

fn main() {
    println!(
        "pendulum linearised at x* = {:?}: A = {:?}, B = {:?} (ZOH at {TS} s), cond(H) = {:.1}",
        Pendulum::X_OP,
        Pendulum::A,
        Pendulum::B,
        Pendulum::COND_H
    );
    let mut ctrl = PendulumMpc::new();
    // 0.2 rad past upright, falling at 0.5 rad/s: the first inputs saturate at −4.
    let pi = core::f64::consts::PI;
    let mut x = [pi + 0.2, 0.5];
    let mut saturated = 0;
    let mut log = common::plot::Log::default();
    println!("{:>4} {:>10} {:>10} {:>8}", "k", "θ − π", "θ̇", "u");
    for k in 0..120 {
        let s = ctrl.step(&x).expect("finite state");
        assert_eq!(s.status, MpcStatus::Solved, "step {k}");
        let u = s.u[0];
        assert!(u.abs() <= 4.0, "torque bound violated at step {k}: {u}");
        log.push(k as f64 * TS, &[x[0] - pi, x[1]], &[u]);
        if u.abs() >= 4.0 - 1e-9 {
            saturated += 1;
        }
        if k % 4 == 0 {
            println!("{k:>4} {:>10.5} {:>10.5} {u:>8.4}", x[0] - pi, x[1]);
        }
        for _ in 0..10 {
            x = rk4(x, u, TS / 10.0);
        }
    }
    println!(
        "{saturated} saturated steps; final θ − π = {:.2e}, θ̇ = {:.2e}",
        x[0] - pi,
        x[1]
    );
    log.write(
        "pendulum_mpc",
        "Pendulum (2.150) balanced by MPC, |u| ≤ 4 N·m",
        (&["θ − π [rad]", "θ̇ [rad/s]"], &[]),
        (&["u [N·m]"], &[("u_min", -4.0), ("u_max", 4.0)]),
    );
    assert!(
        saturated > 0,
        "the example must start where the input saturates"
    );
    assert!((x[0] - pi).abs() < 1e-4 && x[1].abs() < 1e-4);
}
