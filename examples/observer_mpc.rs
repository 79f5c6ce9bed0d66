//! Output feedback with the Kalman filter `#[linear_mpc]` compiles (`observer = kalman`): a DC
//! motor whose angle alone is measured, with noise (σ = 5 mrad), positioned at θ_r = 1 rad
//! under a voltage limit |u| ≤ 1 V while an unmeasured constant load (an input disturbance
//! of −0.3 V equivalent) acts from t = 2 s. The filter estimates the angle, the speed and the
//! load (offset-free model); the MPC compensates the load, so the angle settles at the
//! reference with zero offset. Prints one summary line:
//!
//!     cargo run --release --example observer_mpc
//!
//! `final_offset` is |mean θ − θ_r| over the last 10 s (the noise averages out),
//! `noise_free_offset` the same for a run without noise (zero: offset-free),
//! `max_estimation_error` the largest ‖x − x̂(k|k)‖∞ over the last 10 s, `max_violation` how far
//! any applied input went beyond its bound.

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

/// What one closed-loop run measured.
struct Run {
    /// |mean θ − θ_r| over the last 10 s.
    offset: f64,
    /// Largest ‖x − x̂‖∞ over the last 10 s.
    max_est: f64,
    /// Largest |u| − 1 beyond the bound (0 when none).
    max_violation: f64,
    /// The final disturbance estimate.
    d_hat: f64,
    /// Steps not `Solved`.
    unsolved: usize,
}

const STEPS: usize = 600;
const TAIL: usize = 200;
const THETA_R: f64 = 1.0;
const LOAD: f64 = -0.3;

fn run(sigma: f64) -> Run {
    let (a, b) = (Motor::A, Motor::B);
    let mut ctrl = MotorMpc::new();
    let mut rng = Lcg(2026);
    let mut x = [0.0f64, 0.0];
    let mut r = Run {
        offset: 0.0,
        max_est: 0.0,
        max_violation: 0.0,
        d_hat: 0.0,
        unsolved: 0,
    };
    let mut mean = 0.0;
    for k in 0..STEPS {
        let d = if k >= 40 { LOAD } else { 0.0 }; // the load arrives at t = 2 s, unmeasured
        let y = [x[0] + sigma * rng.normal()];
        // Output feedback: correct the estimate with y, step from it, predict with the input
        // applied (`ctrl.step_output(&y)` does the three).
        let xh = ctrl.observe(&y).expect("finite measurement");
        let s = ctrl.step(&xh).expect("finite estimate");
        ctrl.predict(&s.u).expect("finite input");
        if s.status != MpcStatus::Solved {
            r.unsolved += 1;
        }
        let u = s.u[0];
        r.max_violation = r.max_violation.max(u.abs() - 1.0);
        if k >= STEPS - TAIL {
            r.max_est = r
                .max_est
                .max((x[0] - xh[0]).abs())
                .max((x[1] - xh[1]).abs());
            mean += x[0] / TAIL as f64;
        }
        x = [
            a[0] * x[0] + a[1] * x[1] + b[0] * (u + d),
            a[2] * x[0] + a[3] * x[1] + b[1] * (u + d),
        ];
    }
    r.offset = (mean - THETA_R).abs();
    r.d_hat = ctrl.disturbance()[0];
    r
}

pub fn main() {
    let noisy = run(0.005);
    let exact = run(0.0);
    println!(
        "observer_mpc steps={STEPS} final_offset={:.2e} max_estimation_error={:.2e} max_violation={:.1e} \
         d={LOAD} d_hat={:.4} unsolved={} noise_free_offset={:.1e} kalman_gain=[{:.4}, {:.4}, {:.4}]",
        noisy.offset,
        noisy.max_est,
        noisy.max_violation.max(0.0),
        noisy.d_hat,
        noisy.unsolved,
        exact.offset,
        Motor::KALMAN_GAIN[0],
        Motor::KALMAN_GAIN[1],
        Motor::KALMAN_GAIN[2]
    );
    assert!(noisy.offset < 2e-3, "offset {}", noisy.offset);
    assert!(exact.offset < 1e-9, "noise-free offset {}", exact.offset);
    assert!(noisy.max_violation <= 0.0 && exact.max_violation <= 0.0);
}
