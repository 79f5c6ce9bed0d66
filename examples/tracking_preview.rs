//! The cart–pendulum (x = [p, ṗ, φ, φ̇], u = F; ZOH at 20 ms, N = 40, |F| ≤ 5, |φ| ≤ 0.1)
//! following a 0.2 m sine of the cart position, twice: with the reference preview
//! (`step_with_preview`, the reference of each of the N predicted stages) and with one
//! reference set each step (`set_reference`, constant over the horizon). The plant is the
//! exact discrete model. Prints, per frequency, one line
//! `preview max_error=… max_error_constant_ref=… max_violation=…` (errors of p after the first
//! second, violation of |φ| ≤ 0.1 over both runs).
//!
//!     cargo run --release --example tracking_preview

use mpc::controller::MpcStatus;

#[mpc::linear_mpc(
    a_c = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -0.981, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 21.582, 0.0]],
    b_c = [[0.0], [1.0], [0.0], [-2.0]],
    sample_time = 0.02,
    q = diag(10.0, 0.1, 10.0, 0.1), r = [[0.01]], horizon = 40,
    u_min = [-5.0], u_max = [5.0],
    x_min = [-1e30, -1e30, -0.1, -1e30], x_max = [1e30, 1e30, 0.1, 1e30],
    preview = true,
)]
pub struct CartPole;

const NX: usize = 4;
const N: usize = CartPole::HORIZON;
const TS: f64 = 0.02;

fn next(x: &[f64; NX], u: f64) -> [f64; NX] {
    let mut n = [0.0; NX];
    for (i, ni) in n.iter_mut().enumerate() {
        for (j, xj) in x.iter().enumerate() {
            *ni += CartPole::A[i * NX + j] * xj;
        }
        *ni += CartPole::B[i] * u;
    }
    n
}

/// (max error with preview, with the constant reference, max violation of |φ| ≤ 0.1).
fn run(hz: f64, steps: usize) -> (f64, f64, f64) {
    let w = 2.0 * core::f64::consts::PI * hz;
    // The reference state at step k: position and its velocity, pendulum upright.
    let r = |k: usize| {
        let t = k as f64 * TS;
        [0.2 * (w * t).sin(), 0.2 * w * (w * t).cos(), 0.0, 0.0]
    };
    let (mut x, mut y) = ([0.0; NX], [0.0; NX]);
    let (mut with, mut without) = (CartPoleMpc::new(), CartPoleMpc::new());
    let (mut e_with, mut e_without, mut viol) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..steps {
        let refs: [[f64; NX]; N] = core::array::from_fn(|j| r(k + j + 1));
        let a = with.step_with_preview(&x, &refs).expect("finite state");
        without
            .set_reference(&r(k), &[0.0])
            .expect("finite reference");
        let b = without.step(&y).expect("finite state");
        assert!(
            a.status == MpcStatus::Solved && b.status == MpcStatus::Solved,
            "step {k}: {:?} {:?}",
            a.status,
            b.status
        );
        x = next(&x, a.u[0]);
        y = next(&y, b.u[0]);
        if k as f64 * TS >= 1.0 {
            e_with = e_with.max((x[0] - r(k + 1)[0]).abs());
            e_without = e_without.max((y[0] - r(k + 1)[0]).abs());
        }
        viol = viol.max(x[2].abs() - 0.1).max(y[2].abs() - 0.1);
    }
    (e_with, e_without, viol.max(0.0))
}

fn main() {
    for hz in [0.05, 0.25] {
        let (a, b, v) = run(hz, 1500);
        println!(
            "preview max_error={a:.4} max_error_constant_ref={b:.4} max_violation={v:.2e} (sine {hz} Hz, 0.2 m)"
        );
    }
}
