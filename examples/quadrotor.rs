//! The quadrotor of the OSQP documentation's MPC example (n = 12, m = 4, Ts = 0.1 s, horizon
//! 10): from rest, bring the third state to its reference 1 with thrust bounds, the first two
//! states within ±π/6 and the sixth above −1 (the example's data, `tests/fixtures`). Prints the
//! trajectory and checks every bound.
//!
//!     cargo run --release --example quadrotor

// Matrix–vector products of the simulation read clearest with indices.
#![allow(clippy::needless_range_loop)]

use mpc::controller::MpcStatus;
#[path = "common/mod.rs"]
mod common;

/// Twelve states and four inputs (rotor thrusts about hover) in the OSQP example's ordering.
#[mpc::linear_mpc(
    a = [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
        [0.0488, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0016, 0.0, 0.0, 0.0992, 0.0, 0.0],
        [0.0, -0.0488, 0.0, 0.0, 1.0, 0.0, 0.0, -0.0016, 0.0, 0.0, 0.0992, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0992],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.9734, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0488, 0.0, 0.0, 0.9846, 0.0, 0.0],
        [0.0, -0.9734, 0.0, 0.0, 0.0, 0.0, 0.0, -0.0488, 0.0, 0.0, 0.9846, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.9846],
    ],
    b = [
        [0.0, -0.0726, 0.0, 0.0726],
        [-0.0726, 0.0, 0.0726, 0.0],
        [-0.0152, 0.0152, -0.0152, 0.0152],
        [-0.0, -0.0006, -0.0, 0.0006],
        [0.0006, 0.0, -0.0006, 0.0],
        [0.0106, 0.0106, 0.0106, 0.0106],
        [0.0, -1.4512, 0.0, 1.4512],
        [-1.4512, 0.0, 1.4512, 0.0],
        [-0.3049, 0.3049, -0.3049, 0.3049],
        [-0.0, -0.0236, 0.0, 0.0236],
        [0.0236, 0.0, -0.0236, 0.0],
        [0.2107, 0.2107, 0.2107, 0.2107],
    ],
    q = diag(0.0, 0.0, 10.0, 10.0, 10.0, 10.0, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0),
    r = diag(0.1, 0.1, 0.1, 0.1),
    p = diag(0.0, 0.0, 10.0, 10.0, 10.0, 10.0, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0),
    horizon = 10,
    u_min = [-0.9916, -0.9916, -0.9916, -0.9916],
    u_max = [2.4084, 2.4084, 2.4084, 2.4084],
    x_min = [-PI / 6.0, -PI / 6.0, -1e30, -1e30, -1e30, -1.0, -1e30, -1e30, -1e30, -1e30, -1e30, -1e30],
    x_max = [PI / 6.0, PI / 6.0, 1e30, 1e30, 1e30, 1e30, 1e30, 1e30, 1e30, 1e30, 1e30, 1e30],
    x_ref = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
)]
pub struct Quadrotor;

fn main() {
    const NX: usize = Quadrotor::NX;
    println!(
        "quadrotor: n = {}, m = {}, N = {}, {} inequality rows, cond(H) = {:.1}",
        NX,
        Quadrotor::NU,
        Quadrotor::HORIZON,
        Quadrotor::N_INEQ,
        Quadrotor::COND_H
    );
    let mut ctrl = QuadrotorMpc::new();
    let mut x = [0.0; NX];
    println!(
        "{:>4} {:>8} {:>8} {:>8} {:>8} {:>8} {:>6}",
        "k", "x1", "x2", "x3", "u1", "u2", "iters"
    );
    let mut log = common::plot::Log::default();
    for k in 0..60 {
        let s = ctrl.step(&x).expect("finite state");
        assert_eq!(s.status, MpcStatus::Solved, "step {k}");
        for u in s.u {
            assert!(
                (-0.9916..=2.4084).contains(&u),
                "thrust bound violated at step {k}: {u}"
            );
        }
        log.push(k as f64 * 0.1, &x[..3], &s.u);
        if k % 3 == 0 {
            println!(
                "{k:>4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>6}",
                x[0], x[1], x[2], s.u[0], s.u[1], s.iterations
            );
        }
        let mut next = [0.0; NX];
        for i in 0..NX {
            for j in 0..NX {
                next[i] += Quadrotor::A[i * NX + j] * x[j];
            }
            for j in 0..4 {
                next[i] += Quadrotor::B[i * 4 + j] * s.u[j];
            }
        }
        x = next;
        let lim = core::f64::consts::PI / 6.0 + 1e-9;
        assert!(
            x[0].abs() <= lim && x[1].abs() <= lim && x[5] >= -1.0 - 1e-9,
            "state bound violated at step {k}"
        );
    }
    println!(
        "final third state {:.4} (reference 1); every bound respected",
        x[2]
    );
    log.write(
        "quadrotor",
        "Quadrotor by MPC (Ts = 0.1 s)",
        (
            &["x1 (roll)", "x2 (pitch)", "x3"],
            &[
                ("x_max = π/6", core::f64::consts::PI / 6.0),
                ("x_min = −π/6", -core::f64::consts::PI / 6.0),
                ("x3_ref", 1.0),
            ],
        ),
        (
            &["u1", "u2", "u3", "u4"],
            &[("u_min", -0.9916), ("u_max", 2.4084)],
        ),
    );
    assert!((x[2] - 1.0).abs() < 0.05);
}
