//! Closed-loop behaviour of the generated controllers, simulated with RK4 (the law evaluated
//! inside every stage, i.e. continuous feedback): the tracking error follows the designed
//! error dynamics exactly, the law gives y^(r) = v (checked against hand-derived output
//! derivatives, not the generated Lie derivatives), and faults come back as errors.

#[path = "feedback_common.rs"]
mod common;
#[path = "feedback_models.rs"]
mod models;

use common::rk4;
use models::*;
use mpc::feedback::FeedbackError;
use nalgebra::{SMatrix, SVector};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[test]
fn pendulum_error_decays_with_the_designed_poles() {
    // Poles −2, −3: e(t) = c1 e^(−2t) + c2 e^(−3t), e(0) = −0.5, ė(0) = 0 → c1 = −1.5, c2 = 1.
    assert_eq!(Pendulum::GAINS, [[6.0, 5.0]]);
    let p = PENDULUM;
    let y_ref = Pendulum::constant_reference(&SVector::<f64, 1>::new(1.0));
    let mut x = SVector::<f64, 2>::new(0.5, 0.0);
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    for k in 1..=5000 {
        x = rk4(&x, dt, &mut |x| {
            p.dynamics(x, &p.control(x, &y_ref).unwrap())
        });
        let t = k as f64 * dt;
        let exact = -1.5 * (-2.0 * t).exp() + (-3.0 * t).exp();
        worst = worst.max((x[0] - 1.0 - exact).abs());
    }
    assert!(
        worst < 1e-9,
        "deviation from the designed error dynamics: {worst:e}"
    );
    assert!((x[0] - 1.0).abs() < 1e-4);
}

#[test]
fn predator_prey_tracks_a_sinusoid_at_the_designed_rate() {
    // y_ref = sin t; poles −1, −2: e(t) = c1 e^(−t) + c2 e^(−2t).
    let m = PredatorPrey;
    let reference = |t: f64| SMatrix::<f64, 1, 3>::new(t.sin(), t.cos(), -t.sin());
    let x0 = SVector::<f64, 2>::new(0.3, -0.2);
    // e(0) = 0.3, ė(0) = ẏ(0) − 1 = (0.09 − 0.2) − 1.
    let (e0, de0) = (0.3, 0.09 - 0.2 - 1.0);
    let c2 = -(de0 + e0);
    let c1 = e0 - c2;
    // Augment the state with time so the reference is evaluated inside every RK4 stage.
    let mut s = SVector::<f64, 3>::new(x0[0], x0[1], 0.0);
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    for k in 1..=6000 {
        s = rk4(&s, dt, &mut |s| {
            let x = SVector::<f64, 2>::new(s[0], s[1]);
            let u = m.control(&x, &reference(s[2])).unwrap();
            let d = m.dynamics(&x, &u);
            SVector::<f64, 3>::new(d[0], d[1], 1.0)
        });
        let t = k as f64 * dt;
        let exact = c1 * (-t).exp() + c2 * (-2.0 * t).exp();
        worst = worst.max((s[0] - t.sin() - exact).abs());
    }
    assert!(worst < 1e-8, "deviation: {worst:e}");
}

#[test]
fn two_link_arm_tracks_with_both_forms() {
    // Poles −3, −4 for each joint: e(t) = c1 e^(−3t) + c2 e^(−4t) per joint, ė(0) = 0.
    let y_ref = TwoLinkArm::constant_reference(&SVector::<f64, 2>::new(0.5, -0.3));
    let x0 = SVector::<f64, 4>::new(-0.4, 0.6, 0.0, 0.0);
    let mut xa = x0;
    let mut xb = x0;
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    for k in 1..=4000 {
        xa = rk4(&xa, dt, &mut |x| {
            ARM.dynamics(x, &ARM.control(x, &y_ref).unwrap())
        });
        xb = rk4(&xb, dt, &mut |x| {
            ARM_MECH.dynamics(x, &ARM_MECH.control(x, &y_ref).unwrap())
        });
        let t = k as f64 * dt;
        for (j, target) in [(0, 0.5), (1, -0.3)] {
            let e0 = x0[j] - target;
            // c1 + c2 = e0, −3c1 − 4c2 = 0 → c1 = 4e0, c2 = −3e0
            let exact = 4.0 * e0 * (-3.0 * t).exp() - 3.0 * e0 * (-4.0 * t).exp();
            worst = worst.max((xa[j] - target - exact).abs());
        }
        assert!((xa - xb).norm() < 1e-8, "forms diverge at t = {t}");
    }
    assert!(worst < 1e-8, "deviation: {worst:e}");
}

#[test]
fn companion_error_has_the_complex_poles() {
    // Poles −1, −1 ± i: s³ + 3s² + 4s + 2.
    assert_eq!(Companion3::GAINS, [[2.0, 4.0, 3.0]]);
    let c = COMPANION;
    let y_ref = Companion3::constant_reference(&SVector::<f64, 1>::new(0.0));
    let mut x = SVector::<f64, 3>::new(1.0, 0.0, 0.0);
    let dt = 1e-3;
    // e = x1 obeys e''' + 3e'' + 4e' + 2e = 0 with e(0) = 1, ė(0) = ë(0) = 0. With
    // e = a·e^(−t) + e^(−t)(b cos t + c sin t): a + b = 1, −a − b + c = 0, a − 2c = 0
    // → a = 2, b = −1, c = 1.
    let a = 2.0;
    let b = -1.0;
    let cc = 1.0;
    let mut worst: f64 = 0.0;
    for k in 1..=8000 {
        x = rk4(&x, dt, &mut |x| {
            c.dynamics(x, &c.control(x, &y_ref).unwrap())
        });
        let t = k as f64 * dt;
        let exact = a * (-t).exp() + (-t).exp() * (b * t.cos() + cc * t.sin());
        worst = worst.max((x[0] - exact).abs());
    }
    assert!(worst < 1e-9, "deviation: {worst:e}");
}

#[test]
fn the_law_makes_the_output_derivative_equal_v() {
    // Output derivatives derived by hand from the models (independent of the Lie machinery).
    let mut rng = Rng(7);
    for _ in 0..500 {
        let v = rng.next() * 3.0;
        // Predator–prey: ÿ = 2 x1 ẋ1 + ẋ2.
        let x = SVector::<f64, 2>::new(rng.next(), rng.next());
        let u = PredatorPrey
            .linearizing_control(&x, &SVector::<f64, 1>::new(v))
            .unwrap();
        let d = PredatorPrey.dynamics(&x, &u);
        let ydd = 2.0 * x[0] * d[0] + d[1];
        assert!((ydd - v).abs() < 1e-12 * (1.0 + v.abs()), "{ydd} vs {v}");
        // Pendulum: ÿ = ẋ2.
        let u = PENDULUM
            .linearizing_control(&x, &SVector::<f64, 1>::new(v))
            .unwrap();
        assert!((PENDULUM.dynamics(&x, &u)[1] - v).abs() < 1e-12 * (1.0 + v.abs()));
        // Companion: y''' = ẋ3.
        let x3 = SVector::<f64, 3>::new(rng.next(), rng.next(), rng.next());
        let u = COMPANION
            .linearizing_control(&x3, &SVector::<f64, 1>::new(v))
            .unwrap();
        assert!((COMPANION.dynamics(&x3, &u)[2] - v).abs() < 1e-12 * (1.0 + v.abs()));
        // Ball and beam: y''' = d/dt[B(x1 x4² − G sin x3)] = B(ẋ1 x4² + 2 x1 x4 ẋ4 − G cos x3 ẋ3).
        let x4 = SVector::<f64, 4>::new(rng.next(), rng.next(), rng.next(), rng.next());
        let bb = BALL_BEAM;
        if let Ok(u) = bb.linearizing_control(&x4, &SVector::<f64, 1>::new(v)) {
            let d = bb.dynamics(&x4, &u);
            let y3 = bb.B
                * (d[0] * x4[3].powi(2) + 2.0 * x4[0] * x4[3] * d[3] - bb.G * x4[2].cos() * d[2]);
            assert!(
                (y3 - v).abs() < 1e-8 * (1.0 + v.abs() + u[0].abs()),
                "{y3} vs {v}"
            );
        }
        // Two-link arm: q̈ = v (both forms).
        let xa = SVector::<f64, 4>::new(rng.next(), rng.next(), rng.next(), rng.next());
        let va = SVector::<f64, 2>::new(v, rng.next());
        for (u, d) in [
            {
                let u = ARM.linearizing_control(&xa, &va).unwrap();
                (u, ARM.dynamics(&xa, &u))
            },
            {
                let u = ARM_MECH.linearizing_control(&xa, &va).unwrap();
                (u, ARM_MECH.dynamics(&xa, &u))
            },
        ] {
            let _ = u;
            assert!((d[2] - va[0]).abs() < 1e-10 && (d[3] - va[1]).abs() < 1e-10);
        }
    }
}

#[test]
fn ball_beam_near_the_singular_set_is_an_error_never_nan() {
    // L_g L_f² h = 2 B x1 x4: sample states with x1·x4 tiny or zero.
    let bb = BALL_BEAM;
    let mut rng = Rng(99);
    let mut refused = 0;
    for i in 0..2000 {
        let scale = 10f64.powi(-(i % 16));
        let x = SVector::<f64, 4>::new(
            rng.next() * scale,
            rng.next(),
            rng.next(),
            rng.next() * scale,
        );
        let v = SVector::<f64, 1>::new(rng.next());
        // The rule: det A relative to the magnitude of its terms, here
        // S = 2|B|(1 + |x1|)(1 + |x4|) (states on a unit scale near zero).
        let det = 2.0 * bb.B * x[0] * x[3];
        let ratio = det.abs() / (2.0 * bb.B.abs() * (1.0 + x[0].abs()) * (1.0 + x[3].abs()));
        match bb.linearizing_control(&x, &v) {
            Ok(u) => {
                assert!(u[0].is_finite());
                assert!(
                    ratio >= BallBeam::SINGULAR_TOLERANCE * 0.999,
                    "accepted det {det:e}, ratio {ratio:e}"
                );
            }
            Err(FeedbackError::SingularDecoupling {
                det: d, ratio: r, ..
            }) => {
                assert!(r.abs() < BallBeam::SINGULAR_TOLERANCE);
                assert!(
                    ratio < BallBeam::SINGULAR_TOLERANCE * 1.001,
                    "refused ratio {ratio:e}"
                );
                assert!(
                    (r.abs() - ratio).abs() <= 1e-9 * ratio,
                    "{r:e} vs {ratio:e}"
                );
                assert!((d - det).abs() <= 1e-9 * det.abs(), "{d:e} vs {det:e}");
                refused += 1;
            }
            Err(e) => panic!("unexpected {e:?}"),
        }
    }
    assert!(refused > 500, "{refused}");
    // Exactly on the singular set.
    let x = SVector::<f64, 4>::new(0.0, 0.3, 0.1, 0.0);
    assert!(matches!(
        bb.linearizing_control(&x, &SVector::<f64, 1>::new(1.0)),
        Err(FeedbackError::SingularDecoupling { .. })
    ));
}

#[test]
fn non_finite_state_reference_or_parameter_is_an_error() {
    let p = PENDULUM;
    let nan = SVector::<f64, 2>::new(0.1, f64::NAN);
    assert_eq!(
        p.linearizing_control(&nan, &SVector::<f64, 1>::new(0.0)),
        Err(FeedbackError::NonFiniteState { index: 1 })
    );
    let x = SVector::<f64, 2>::new(0.1, 0.0);
    assert_eq!(
        p.linearizing_control(&x, &SVector::<f64, 1>::new(f64::INFINITY)),
        Err(FeedbackError::NonFiniteReference { index: 0 })
    );
    let y_ref = SMatrix::<f64, 1, 3>::new(0.0, f64::NAN, 0.0);
    assert!(matches!(
        p.control(&x, &y_ref),
        Err(FeedbackError::NonFiniteReference { .. })
    ));
    let bad = Pendulum {
        m: f64::NAN,
        ..PENDULUM
    };
    assert_eq!(
        bad.linearizing_control(&x, &SVector::<f64, 1>::new(0.0)),
        Err(FeedbackError::NonFiniteParameter { name: "m" })
    );
    // Zero mass: A = 1/(m l²) is infinite, the law is refused rather than NaN.
    let zero = Pendulum { m: 0.0, ..PENDULUM };
    assert!(
        zero.linearizing_control(&x, &SVector::<f64, 1>::new(0.0))
            .is_err()
    );
    let xa = SVector::<f64, 4>::new(0.0, 0.0, f64::NEG_INFINITY, 0.0);
    assert!(matches!(
        ARM_MECH.linearizing_control(&xa, &SVector::<f64, 2>::zeros()),
        Err(FeedbackError::NonFiniteState { index: 2 })
    ));
}

#[test]
fn f32_and_f64_agree() {
    let mut rng = Rng(3);
    for _ in 0..100 {
        let x = SVector::<f64, 4>::new(rng.next(), rng.next(), rng.next(), rng.next());
        let v = SVector::<f64, 2>::new(rng.next(), rng.next());
        let u64_ = ARM.linearizing_control(&x, &v).unwrap();
        let u32_ = ARM
            .linearizing_control(&x.cast::<f32>(), &v.cast::<f32>())
            .unwrap();
        assert!((u32_.cast::<f64>() - u64_).norm() < 1e-4 * (1.0 + u64_.norm()));
    }
}
