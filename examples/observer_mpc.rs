//! Output feedback with the Kalman filter `#[linear_mpc]` compiles (`observer = kalman`): a DC
//! motor whose angle alone is measured, with noise (σ = 5 mrad), positioned at θ_r = 1 rad
//! under a voltage limit |u| ≤ 1 V while an unmeasured constant load (an input disturbance
//! of −0.3 V equivalent) acts from t = 2 s. The filter estimates the angle, the speed and the
//! load (offset-free model); the MPC compensates the load, so the angle settles at the
//! reference with zero offset. Prints one summary line:
//!
//!     cargo run --release --example observer_mpc
//!
//! `final_offset` is |mean θ − θ_r| over the last 2 s (noise averages out; it is zero without
//! noise), `max_estimation_error` the largest ‖x − x̂‖∞ over the last 10 s, `max_violation` how
//! far any applied input went beyond its bound.

use mpc::controller::MpcStatus;

/// θ̇ = ω, ω̇ = −ω/τ + (K/τ) u (τ = 0.5 s, K = 2 rad/s/V), sampled at 50 ms.
#[mpc::linear_mpc(
    a_c = [[0.0, 1.0], [0.0, -2.0]],
    b_c = [[0.0], [4.0]],
    sample_time = 0.05,
    c = [[1.0, 0.0]],
    q = diag(10.0, 0.1),
    r = [[0.1]],
    horizon = 30,
    u_min = [-1.0],
    u_max = [1.0],
    y_ref = [1.0],
    offset_free = true,
    observer = kalman,
    process_noise = [1e-7, 1e-5],
    measurement_noise = [2.5e-5],
    disturbance_noise = [1e-4],
)]
pub struct Motor;

/// Knuth's MMIX linear congruential generator with Box–Muller normals (deterministic noise).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

pub fn main() {
    const STEPS: usize = 600;
    const SIGMA: f64 = 0.005;
    let (a, b, theta_r) = (Motor::A, Motor::B, 1.0);
    let mut ctrl = MotorMpc::new();
    let mut rng = Lcg(2026);
    let mut x = [0.0f64, 0.0];
    let (mut max_est, mut max_violation, mut tail, mut unsolved) = (0.0f64, 0.0f64, 0.0, 0);
    let mut d = 0.0;
    for k in 0..STEPS {
        if k == 40 {
            d = -0.3; // the load arrives at t = 2 s, unmeasured
        }
        let y = [x[0] + SIGMA * rng.normal()];
        let s = ctrl.step_output(&y).expect("finite measurement");
        if s.status != MpcStatus::Solved {
            unsolved += 1;
        }
        let u = s.u[0];
        max_violation = max_violation.max(u.abs() - 1.0).max(0.0);
        if k >= STEPS - 200 {
            let xh = ctrl.state_estimate();
            max_est = max_est.max((x[0] - xh[0]).abs()).max((x[1] - xh[1]).abs());
        }
        if k >= STEPS - 40 {
            tail += x[0] / 40.0;
        }
        x = [
            a[0] * x[0] + a[1] * x[1] + b[0] * (u + d),
            a[2] * x[0] + a[3] * x[1] + b[1] * (u + d),
        ];
    }
    let offset = (tail - theta_r).abs();
    let d_hat = ctrl.disturbance()[0];
    println!(
        "observer_mpc steps={STEPS} final_offset={offset:.2e} max_estimation_error={max_est:.2e} \
         max_violation={max_violation:.1e} d={d} d_hat={d_hat:.4} unsolved={unsolved} \
         kalman_gain=[{:.4}, {:.4}, {:.4}]",
        Motor::KALMAN_GAIN[0],
        Motor::KALMAN_GAIN[1],
        Motor::KALMAN_GAIN[2]
    );
    assert!(offset < 5e-3, "offset {offset}");
    assert!(max_violation == 0.0);
}
