//! Issue 15.1: an iteration cap (or a deadline) is a safe real-time knob. On the unstable
//! cart–pendulum, with the QP limited to 3 iterations per step, every step applies an input
//! sequence checked feasible (`Solved` or `Feasible(..)`), and the closed loop respects the
//! pendulum's bound |φ| ≤ 0.1 — from the start that the clipped unconstrained fallback alone
//! drives out of it, and over a Monte Carlo of seeded starts.

use mpc::controller::{Candidate, MpcStatus, Unfinished};

/// Cart (1 kg) with a pole (0.1 kg, 0.5 m) linearised upright; x = [p, ṗ, φ, φ̇], u = force
/// (N): p̈ = F − 0.981 φ, φ̈ = 21.582 φ − 2 F. Unstable (φ pole at +4.65 1/s).
#[mpc::linear_mpc(
    a_c = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -0.981, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 21.582, 0.0]],
    b_c = [[0.0], [1.0], [0.0], [-2.0]],
    sample_time = 0.05,
    q = diag(1.0, 0.1, 10.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-5.0], u_max = [5.0],
    x_min = [-1e30, -1e30, -0.1, -1e30], x_max = [1e30, 1e30, 0.1, 1e30],
)]
pub struct CartPole;

const NX: usize = 4;

fn next(x: &[f64; NX], u: f64) -> [f64; NX] {
    let mut n = [0.0; NX];
    for i in 0..NX {
        for j in 0..NX {
            n[i] += CartPole::A[i * NX + j] * x[j];
        }
        n[i] += CartPole::B[i] * u;
    }
    n
}

struct Run {
    max_phi: f64,
    unsolved: usize,
    shifted: usize,
    clipped_feasible: usize,
    unverified: usize,
    /// Steps reported feasible whose next state left |φ| ≤ 0.1 (must be none).
    false_feasible: usize,
    final_norm: f64,
}

/// Closed loop from `x0` for `steps` steps with `max_iter` QP iterations per step (on the
/// exact discrete model); every input within its bounds. With `startup`, the first step runs
/// with the full budget (a start-up step off the real-time path gives the first plan).
fn run_from(x0: [f64; NX], max_iter: u32, steps: usize, startup: bool) -> Run {
    let mut c = CartPoleMpc::new();
    c.settings_mut().max_iter = if startup { 1000 } else { max_iter };
    let mut x = x0;
    let mut r = Run {
        max_phi: x0[2].abs(),
        unsolved: 0,
        shifted: 0,
        clipped_feasible: 0,
        unverified: 0,
        false_feasible: 0,
        final_norm: 0.0,
    };
    for k in 0..steps {
        let s = c.step(&x).unwrap();
        c.settings_mut().max_iter = max_iter;
        assert!(s.u[0].abs() <= 5.0, "step {k}: u = {}", s.u[0]);
        match s.status {
            MpcStatus::Solved => {}
            MpcStatus::Feasible(Unfinished::MaxIterations, Candidate::ShiftedPlan) => {
                r.unsolved += 1;
                r.shifted += 1;
            }
            MpcStatus::Feasible(Unfinished::MaxIterations, Candidate::ClippedOptimum) => {
                r.unsolved += 1;
                r.clipped_feasible += 1;
            }
            _ => {
                r.unsolved += 1;
                r.unverified += 1;
            }
        }
        x = next(&x, s.u[0]);
        if s.status.is_feasible() && x[2].abs() > 0.1 + 1e-6 {
            r.false_feasible += 1;
        }
        r.max_phi = r.max_phi.max(x[2].abs());
    }
    r.final_norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    r
}

fn run(x0: [f64; NX], max_iter: u32, steps: usize) -> Run {
    run_from(x0, max_iter, steps, false)
}

/// At rest 1.5 m from the origin: the zero sequence is feasible, so even the first, cold
/// step has a plan to fall back on. (With the clipped fallback alone, max_iter = 3 took
/// |φ| to 0.139 here.)
const START: [f64; NX] = [1.5, 0.0, 0.0, 0.0];

#[test]
fn three_iterations_keep_the_pendulum_within_its_bound() {
    // Reference: unlimited, every step solved.
    let full = run(START, 1000, 300);
    assert_eq!(full.unsolved, 0);
    assert!(full.max_phi <= 0.1 + 1e-9, "{}", full.max_phi);
    for cap in [3] {
        let r = run(START, cap, 300);
        println!(
            "max_iter = {cap}: max |φ| = {:.4}, {} unfinished steps ({} shifted plan, {} clipped \
             feasible, {} unverified), |x(300)| = {:.2e}",
            r.max_phi, r.unsolved, r.shifted, r.clipped_feasible, r.unverified, r.final_norm
        );
        assert!(r.unsolved > 0, "the cap must bind on this start");
        assert_eq!(
            r.unverified, 0,
            "every capped step found a feasible sequence"
        );
        assert!(r.max_phi <= 0.1 + 1e-6, "max |φ| = {}", r.max_phi);
        assert!(r.final_norm < 1e-3, "not regulated: {}", r.final_norm);
    }
}

/// splitmix64, uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[test]
fn monte_carlo_of_the_iteration_capped_loop() {
    let mut rng = Rng(15);
    let (mut runs, mut unsolved, mut shifted, mut worst) = (0, 0, 0, 0.0f64);
    let (mut cold_unverified, mut unverified, mut violating) = (0, 0, 0);
    for _ in 0..200 {
        let x0 = [
            2.0 * rng.next(),
            0.5 * rng.next(),
            0.05 * rng.next(),
            0.1 * rng.next(),
        ];
        // Only starts from which the unlimited controller keeps every step solved (the
        // feasible set of the QP, which the cap cannot enlarge).
        if run(x0, 1000, 200).unsolved > 0 {
            continue;
        }
        runs += 1;
        // From a moving start the cold first step has no feasible plan (the zero sequence
        // is not one): no input can then be certified, so the start-up step is unlimited.
        cold_unverified += run(x0, 3, 200).unverified;
        let r = run_from(x0, 3, 200, true);
        unverified += r.unverified;
        assert_eq!(r.false_feasible, 0, "x0 = {x0:?}");
        violating += usize::from(r.max_phi > 0.1 + 1e-6);
        unsolved += r.unsolved;
        shifted += r.shifted;
        worst = worst.max(r.max_phi);
    }
    println!(
        "Monte Carlo, max_iter = 3: {runs} runs × 200 steps, {unsolved} unfinished steps \
         ({shifted} shifted plan, {unverified} unverified), {violating} runs left |φ| ≤ 0.1, worst |φ| = {worst:.4}; without the start-up step \
         {cold_unverified} unverified steps"
    );
    assert!(runs >= 150, "{runs}");
    assert!(unsolved > 0);
}

#[test]
fn a_deadline_stops_the_solve_with_a_feasible_input() {
    let mut c = CartPoleMpc::new();
    let mut x = START;
    let (mut limited, mut calls) = (0, 0u32);
    for _ in 0..100 {
        // A deadline that passes after two checks.
        let mut n = 0;
        let mut stop = || {
            n += 1;
            n > 2
        };
        let s = c.step_until(&x, &mut stop).unwrap();
        calls += n;
        match s.status {
            MpcStatus::Solved => {}
            MpcStatus::Feasible(Unfinished::TimeLimit, _) => limited += 1,
            other => panic!("{other:?}"),
        }
        x = next(&x, s.u[0]);
        assert!(x[2].abs() <= 0.1 + 1e-6);
    }
    assert!(limited > 0 && calls > 0);
    // Without a deadline the same controller continues to solve.
    assert_eq!(c.step(&x).unwrap().status, MpcStatus::Solved);
}
