//! The double integrator of `tests/fixtures/mpc_benchmarks.json` (x = [position, velocity],
//! Ts = 0.1 s, |u| ≤ 1, horizon 50) driven from x = [5, 0] to the origin by the controller
//! `#[linear_mpc]` compiled from the declaration below. Prints the trajectory and checks that
//! every applied input is within its bounds.
//!
//!     cargo run --release --example double_integrator_mpc

use mpc::controller::MpcStatus;
#[path = "common/mod.rs"]
mod common;

/// x(k+1) = [[1, 0.1], [0, 1]] x(k) + [0.005, 0.1] u(k) (2.112).
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    p = diag(1.0, 1.0),
    horizon = 50,
    u_min = [-1.0],
    u_max = [1.0],
)]
pub struct DoubleIntegrator;

pub fn main() {
    println!(
        "double integrator: n = {}, m = {}, N = {}, cond(H) = {:.2}",
        DoubleIntegrator::NX,
        DoubleIntegrator::NU,
        DoubleIntegrator::HORIZON,
        DoubleIntegrator::COND_H
    );
    let mut ctrl = DoubleIntegratorMpc::new();
    let mut x = [5.0, 0.0];
    println!(
        "{:>4} {:>10} {:>10} {:>8} {:>6}",
        "k", "position", "velocity", "u", "iters"
    );
    let mut log = common::plot::Log::default();
    for k in 0..120 {
        let s = ctrl.step(&x).expect("finite state");
        assert_eq!(s.status, MpcStatus::Solved, "step {k}");
        let u = s.u[0];
        assert!(
            (-1.0..=1.0).contains(&u),
            "input bound violated at step {k}: {u}"
        );
        log.push(k as f64 * 0.1, &x, &[u]);
        if k % 5 == 0 {
            println!(
                "{k:>4} {:>10.5} {:>10.5} {u:>8.4} {:>6}",
                x[0], x[1], s.iterations
            );
        }
        x = [x[0] + 0.1 * x[1] + 0.005 * u, x[1] + 0.1 * u];
    }
    println!(
        "final state [{:.2e}, {:.2e}]; every input within [-1, 1]",
        x[0], x[1]
    );
    log.write(
        "double_integrator_mpc",
        "Double integrator by MPC (N = 50, |u| ≤ 1)",
        (&["position", "velocity"], &[]),
        (&["u"], &[("u_min", -1.0), ("u_max", 1.0)]),
    );
    assert!(x[0].abs() < 1e-3 && x[1].abs() < 1e-3);
}
