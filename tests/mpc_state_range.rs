//! The range of measured states a generated controller accepts (issue 11, items 9 and 10).
//!
//! - Soft state and output bounds can always be met with slack, so a step of a softened
//!   controller is `Solved` for every state within ±`state_limit` (0.01/ε: 4.5e13 in `f64`,
//!   8.4e4 in `f32`), never `Infeasible`; beyond it the step is the error `StateOutOfRange`
//!   and nothing changes.
//! - One wild measurement under `offset_free` no longer corrupts the disturbance estimate for
//!   good: beyond the range it is refused before the observer sees it; within the range the
//!   observer skips implausible updates (|d̂| beyond the input span), and the loop recovers.

use mpc::controller::{MpcError, MpcStatus, state_limit};

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-1e30, -0.5], x_max = [1e30, 0.5],
    soft_penalty = 1e3,
)]
pub struct SoftDi;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-2.0, -0.5], x_max = [2.0, 0.5],
    du_min = [-0.3], du_max = [0.3], soft_penalty = 1e3,
)]
pub struct SoftRateDi;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.01]], horizon = 15,
    u_min = [-5.0], u_max = [5.0], y_min = [-1.5], y_max = [1.5], soft_penalty = 1e3,
    y_ref = [1.0], offset_free = true,
)]
pub struct SoftOffsetFree;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.01]], horizon = 20,
    u_min = [-5.0], u_max = [5.0], y_ref = [1.0], offset_free = true,
)]
pub struct OffsetFree;

/// xorshift64*.
struct Rng(u64);
impl Rng {
    fn uni(&mut self, a: f64, b: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        a + (b - a) * ((r >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// States of log-uniform magnitude 1 … 10^`top` in random directions (some along an axis).
fn states(rng: &mut Rng, count: usize, top: f64) -> Vec<[f64; 2]> {
    (0..count)
        .map(|k| {
            let r = 10f64.powf(rng.uni(0.0, top));
            let t = rng.uni(0.0, std::f64::consts::TAU);
            match k % 4 {
                0 => [r, 0.0],
                1 => [0.0, -r],
                _ => [r * t.cos(), r * t.sin()],
            }
        })
        .collect()
}

macro_rules! soft_range {
    ($ctrl:ident, $t:ty, $seed:expr) => {{
        let lim = state_limit::<$t>() as f64;
        let mut rng = Rng($seed);
        let mut c = $ctrl::<$t>::default();
        let mut solved = 0;
        for (k, x) in states(&mut rng, 400, lim.log10()).into_iter().enumerate() {
            if k % 3 == 0 {
                c.reset();
            }
            let xt = [x[0] as $t, x[1] as $t];
            if xt.iter().any(|v| v.abs() > state_limit::<$t>()) {
                continue;
            }
            let s = c.step(&xt).expect("within range");
            assert_eq!(
                s.status,
                MpcStatus::Solved,
                "{} ({}) at x = {x:?}: soft bounds are met with slack",
                stringify!($ctrl),
                stringify!($t)
            );
            assert!(s.max_slack.is_finite() && s.u.iter().all(|u| u.abs() <= 5.0));
            solved += 1;
        }
        assert!(solved > 350, "{solved}");
        // Beyond the range: an error naming the entry, and nothing changes.
        let before = c.u_seq();
        for (x, i) in [
            ([lim * 1.01, 0.0], 0),
            ([0.0, -lim * 2.0], 1),
            ([1e300, 1e300], 0),
        ] {
            let xt = [x[0] as $t, x[1] as $t];
            if xt.iter().all(|v| v.is_finite()) {
                assert_eq!(
                    c.step(&xt).map(|s| s.status),
                    Err(MpcError::StateOutOfRange(i))
                );
                assert_eq!(c.u_seq(), before);
            }
        }
    }};
}

#[test]
fn soft_bounds_are_solved_over_the_whole_range() {
    soft_range!(SoftDiMpc, f64, 1);
    soft_range!(SoftDiMpc, f32, 2);
    soft_range!(SoftRateDiMpc, f64, 3);
    soft_range!(SoftRateDiMpc, f32, 4);
    soft_range!(SoftOffsetFreeMpc, f64, 5);
    soft_range!(SoftOffsetFreeMpc, f32, 6);
}

/// The instance: |x| = 1e15 on soft state bounds was `Infeasible`.
#[test]
fn soft_bounds_at_1e15_are_out_of_range_not_infeasible() {
    let mut c = SoftDiMpc::new();
    assert_eq!(
        c.step(&[0.0, 1e15]).map(|s| s.status),
        Err(MpcError::StateOutOfRange(1))
    );
    assert_eq!(c.step(&[0.0, 1e13]).unwrap().status, MpcStatus::Solved);
}

/// The offset-free loop of `mpc_features` with a constant load, and one outlier `x_bad` at
/// step 150: (steps Solved after it, final output error, largest |d̂| seen).
fn offset_free_loop(x_bad: [f64; 2]) -> (usize, f64, f64) {
    let load = -0.7;
    let mut c = OffsetFreeMpc::new();
    let mut x = [0.0, 0.0];
    let mut u = [0.0];
    let (mut solved_after, mut d_max) = (0, 0.0f64);
    for k in 0..400 {
        let meas = if k == 150 { x_bad } else { x };
        match c.step(&meas) {
            Ok(s) => {
                u = s.u;
                if k > 150 && s.status == MpcStatus::Solved {
                    solved_after += 1;
                }
            }
            Err(e) => {
                // Refused: nothing changed, the plant keeps the last input.
                assert_eq!(e, MpcError::StateOutOfRange(0));
                assert_eq!(k, 150);
            }
        }
        d_max = d_max.max(c.disturbance()[0].abs());
        let (a, b) = (&OffsetFree::A, &OffsetFree::B);
        x = [
            a[0] * x[0] + a[1] * x[1] + b[0] * (u[0] + load),
            a[2] * x[0] + a[3] * x[1] + b[1] * (u[0] + load),
        ];
    }
    (solved_after, (x[0] - 1.0).abs(), d_max)
}

#[test]
fn one_outlier_does_not_corrupt_the_disturbance_estimate() {
    let (clean_solved, clean_err, clean_d) = offset_free_loop([0.0, 0.0]);
    assert!(
        clean_err < 1e-6 && clean_solved == 249,
        "{clean_solved} {clean_err}"
    );
    // Beyond the range: refused before the observer, the loop continues as if it was a
    // dropped sample.
    let (solved, err, d_max) = offset_free_loop([1e300, 0.0]);
    assert_eq!(solved, 249);
    assert!(err < 1e-6, "output error {err}");
    assert!(d_max <= clean_d + 1e-9, "{d_max} vs {clean_d}");
    // Within the range but wild: the observer skips the implausible updates (|d̂| stays
    // within the input span 10) and every later step is solved again within two steps.
    for bad in [[1e12, 0.0], [-3e4, 5e3], [40.0, 0.0]] {
        let (solved, err, d_max) = offset_free_loop(bad);
        assert!(
            solved >= 247,
            "{bad:?}: {solved} steps solved after the outlier"
        );
        assert!(err < 1e-6, "{bad:?}: output error {err}");
        assert!(d_max <= 10.0, "{bad:?}: |d̂| reached {d_max}");
    }
}
