//! The oscillating masses of Wang & Boyd, "Fast model predictive control using online
//! optimization" (2010): six masses on a line joined by springs, three actuators, ZOH at
//! Ts = 0.5 s, |u| ≤ 0.5, |x| ≤ 4, horizon 30 (90 QP variables, 720 state-bound rows).
//! The continuous model is discretised by the macro at compile time. A seeded disturbance
//! (uniform ±0.5 on the velocities, as in the paper) acts at every step; the example prints the
//! trajectory and checks every bound.
//!
//!     cargo run --release --example oscillating_masses

// Matrix–vector products of the simulation read clearest with indices.
#![allow(clippy::needless_range_loop)]

use mpc::controller::MpcStatus;
#[path = "common/mod.rs"]
mod common;

/// States: six positions then six velocities; inputs: a force on mass 1, and two tensions.
#[mpc::linear_mpc(
    a_c = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        [-2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, -2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, -2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, -2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ],
    b_c = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, -1.0],
    ],
    sample_time = 0.5,
    q = diag(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    r = diag(1.0, 1.0, 1.0),
    p = diag(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    horizon = 30,
    u_min = [-0.5, -0.5, -0.5],
    u_max = [0.5, 0.5, 0.5],
    x_min = [-4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0],
    x_max = [4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0],
)]
pub struct Masses;

/// xorshift64*: a small seeded generator, uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545F4914F6CDD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn main() {
    const NX: usize = Masses::NX;
    println!(
        "oscillating masses: n = {}, m = {}, N = {}, {} QP variables, {} inequality rows, cond(H) = {:.2}",
        NX,
        Masses::NU,
        Masses::HORIZON,
        Masses::N_VAR,
        Masses::N_INEQ,
        Masses::COND_H
    );
    let mut ctrl = MassesMpc::new();
    let mut rng = Rng(0x5EED);
    let mut x = [0.0; NX];
    for xi in x.iter_mut().take(6) {
        *xi = 1.5 * rng.next();
    }
    println!(
        "{:>4} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>6}",
        "k", "x1", "x2", "x3", "u1", "u2", "u3", "iters"
    );
    let mut worst = 0.0f64;
    let mut log = common::plot::Log::default();
    for k in 0..100 {
        let s = ctrl.step(&x).expect("finite state");
        assert_eq!(s.status, MpcStatus::Solved, "step {k}");
        for u in s.u {
            assert!(u.abs() <= 0.5, "input bound violated at step {k}: {u}");
        }
        log.push(k as f64 * 0.5, &x[..6], &s.u);
        if k % 5 == 0 {
            println!(
                "{k:>4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>6}",
                x[0], x[1], x[2], s.u[0], s.u[1], s.u[2], s.iterations
            );
        }
        let mut next = [0.0; NX];
        for i in 0..NX {
            for j in 0..NX {
                next[i] += Masses::A[i * NX + j] * x[j];
            }
            for j in 0..3 {
                next[i] += Masses::B[i * 3 + j] * s.u[j];
            }
        }
        for v in next.iter_mut().skip(6) {
            *v += 0.5 * rng.next();
        }
        x = next;
        worst = x.iter().fold(worst, |w, v| w.max(v.abs()));
        assert!(worst <= 4.0, "state bound violated at step {k}");
    }
    println!("largest |x| over the run: {worst:.3} (bound 4); every input within ±0.5");
    log.write(
        "oscillating_masses",
        "Oscillating masses by MPC (Ts = 0.5 s, N = 30)",
        (
            &["x1", "x2", "x3", "x4", "x5", "x6"],
            &[("x_min", -4.0), ("x_max", 4.0)],
        ),
        (&["u1", "u2", "u3"], &[("u_min", -0.5), ("u_max", 0.5)]),
    );
}
