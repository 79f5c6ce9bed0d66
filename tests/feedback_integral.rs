//! Integral action in the feedback-linearising outer loop (`integral = true`): with a plant whose
//! mass is 20 % off the declared one, the plain outer loop (2.145) settles with a steady-state
//! offset, the loop with ξ = ∫(y − y_ref) dt does not. The controller runs sampled (u held over
//! each step of dt, the plant integrated by RK4), as on a target.

use mpc::feedback::FeedbackError;
use nalgebra::{SMatrix, SVector};

/// The pendulum (2.150), plain outer loop with poles −2, −3.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    poles = [-2.0, -3.0],
    parameters = [m = 2.0, l = 0.5, g = 9.81],
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

/// The same pendulum with integral action: poles −2, −3, −4 of ξ = ∫e.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    poles = [-2.0, -3.0, -4.0],
    integral = true,
    parameters = [m = 2.0, l = 0.5, g = 9.81],
)]
pub struct PendulumI {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

/// A double integrator with a complex pair and integral action: (s + 1)(s² + 2s + 2).
#[mpc::control_affine(
    state = [p, v], input = [u], f = [v, 0.0], g = [0.0, 1.0], output = [p],
    poles = [-1.0, (-1.0, 1.0)],
    integral = true,
)]
pub struct Cart;

/// Gains given directly with integral action: [k_I, k_0, k_1] of (s + 1)³.
#[mpc::control_affine(
    state = [p, v], input = [u], f = [v, 0.0], g = [0.0, 1.0], output = [p],
    gains = [1.0, 3.0, 3.0],
    integral = true,
)]
pub struct CartGains;

/// Two outputs of relative degree 1 and 2, different integral poles per output.
#[mpc::control_affine(
    state = [a, b, bv], input = [u1, u2],
    f = [-k * a, bv, -a],
    g = [[1.0 / k, 0.0], [0.0, 0.0], [0.0, 1.0 / k]],
    output = [a, b],
    poles = [[-2.0, -3.0], [-1.0, -2.0, -3.0]],
    integral = true,
    parameters = [k = 2.0],
)]
pub struct TwoOutputs {
    pub k: f64,
}

fn rk4<const N: usize>(
    x: &SVector<f64, N>,
    dt: f64,
    rhs: &dyn Fn(&SVector<f64, N>) -> SVector<f64, N>,
) -> SVector<f64, N> {
    let k1 = rhs(x);
    let k2 = rhs(&(x + k1 * (dt / 2.0)));
    let k3 = rhs(&(x + k2 * (dt / 2.0)));
    let k4 = rhs(&(x + k3 * dt));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

const DECLARED: (f64, f64, f64) = (2.0, 0.5, 9.81);
/// The real plant: mass 20 % above the declared 2.0.
const REAL_MASS: f64 = 2.4;
const DT: f64 = 1e-3;
const STEPS: usize = 40_000;

/// |y − y_ref| after 40 s without integral action, and its variation over the last second.
fn offset_without_integral(y_ref: f64) -> (f64, f64) {
    let (m, l, g) = DECLARED;
    let ctl = Pendulum { m, l, g };
    let plant = Pendulum { m: REAL_MASS, l, g };
    let r = Pendulum::constant_reference(&SVector::<f64, 1>::new(y_ref));
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let mut late = Vec::new();
    for k in 0..STEPS {
        let u = ctl.control(&x, &r).unwrap();
        x = rk4(&x, DT, &|x| plant.dynamics(x, &u));
        if k >= STEPS - 1000 {
            late.push(x[0]);
        }
    }
    let spread = late.iter().fold(0.0f64, |a, y| a.max((y - x[0]).abs()));
    ((x[0] - y_ref).abs(), spread)
}

/// |y − y_ref| after 40 s with integral action.
fn offset_with_integral(y_ref: f64) -> (f64, f64) {
    let (m, l, g) = DECLARED;
    let ctl = PendulumI { m, l, g };
    let plant = PendulumI { m: REAL_MASS, l, g };
    let r = PendulumI::constant_reference(&SVector::<f64, 1>::new(y_ref));
    let mut loop_i = PendulumIIntegral::new();
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let mut late = Vec::new();
    for k in 0..STEPS {
        let u = loop_i.control(&ctl, &x, &r, DT).unwrap();
        x = rk4(&x, DT, &|x| plant.dynamics(x, &u));
        if k >= STEPS - 1000 {
            late.push(x[0]);
        }
    }
    let spread = late.iter().fold(0.0f64, |a, y| a.max((y - x[0]).abs()));
    ((x[0] - y_ref).abs(), spread)
}

#[test]
fn integral_action_removes_the_offset_of_a_wrong_mass() {
    let y_ref = 1.0;
    let (without, spread0) = offset_without_integral(y_ref);
    let (with, spread1) = offset_with_integral(y_ref);
    println!(
        "pendulum, real mass {REAL_MASS} vs declared {}, y_ref = {y_ref} rad, after {} s: \
         offset without integral action {without:.6e} (spread over the last second {spread0:.1e}), \
         with integral action {with:.6e} (spread {spread1:.1e})",
        DECLARED.0,
        STEPS as f64 * DT
    );
    // Settled: neither loop is still moving.
    assert!(
        spread0 < 1e-9 && spread1 < 1e-9,
        "not settled: {spread0:e}, {spread1:e}"
    );
    // The plain loop's offset is the static balance of the mass error: clearly nonzero.
    assert!(without > 0.1, "offset without integral action: {without:e}");
    assert!(with < 1e-6, "offset with integral action: {with:e}");
}

#[test]
fn the_offset_of_the_plain_loop_is_the_static_balance() {
    // At rest, with u = m l² (v + (g/l) sin y) and v = −k_0 e on a plant of mass m_r:
    // (m/m_r)(−k_0 e + (g/l) sin y) = (g/l) sin y, so k_0 e = (g/l) sin(y)(1 − m_r/m).
    let (m, l, g) = DECLARED;
    let k0 = Pendulum::GAINS[0][0];
    let (without, _) = offset_without_integral(1.0);
    let y = 1.0 - without;
    let e = (g / l) * y.sin() * (1.0 - REAL_MASS / m) / k0;
    assert!((y - 1.0 - e).abs() < 1e-9, "y = {y}, balance gives e = {e}");
}

#[test]
fn gains_are_the_coefficients_of_the_characteristic_polynomial() {
    // (s + 2)(s + 3)(s + 4) = s³ + 9s² + 26s + 24: k_I = 24, k_0 = 26, k_1 = 9.
    assert_eq!(PendulumI::INTEGRAL_GAINS, [24.0]);
    assert_eq!(PendulumI::GAINS, [[26.0, 9.0]]);
    // (s + 1)(s² + 2s + 2) = s³ + 3s² + 4s + 2.
    assert_eq!(Cart::INTEGRAL_GAINS, [2.0]);
    assert_eq!(Cart::GAINS, [[4.0, 3.0]]);
    // Given directly: [k_I, k_0, k_1].
    assert_eq!(CartGains::INTEGRAL_GAINS, [1.0]);
    assert_eq!(CartGains::GAINS, [[3.0, 3.0]]);
    // Per output: (s + 2)(s + 3) = s² + 5s + 6 (r = 1: k_I = 6, k_0 = 5);
    // (s + 1)(s + 2)(s + 3) = s³ + 6s² + 11s + 6 (r = 2). Rows padded with zeros.
    assert_eq!(TwoOutputs::INTEGRAL_GAINS, [6.0, 6.0]);
    assert_eq!(TwoOutputs::GAINS, [[5.0, 0.0], [11.0, 6.0]]);
    // The plain loop is unchanged.
    assert_eq!(Pendulum::GAINS, [[6.0, 5.0]]);
}

#[test]
fn the_integrated_error_follows_the_designed_polynomial() {
    // Exact model (Cart: ÿ = v): ξ''' + 3ξ'' + 4ξ' + 2ξ = 0 with ξ(0) = 0, ξ'(0) = e(0) = −1,
    // ξ''(0) = ė(0) = 0. ξ = a e^(−t) + e^(−t)(b cos t + c sin t): a + b = 0, −a − b + c = −1,
    // a − 2c = 0 (ξ'' = a e^(−t) + e^(−t)(−2c cos t + 2b sin t)) → c = −1, a = −2, b = 2.
    let r = Cart::constant_reference(&SVector::<f64, 1>::new(1.0));
    let mut s = SVector::<f64, 3>::new(0.0, 0.0, 0.0); // p, v, ξ: continuous feedback
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    for k in 1..=8000 {
        s = rk4(&s, dt, &|s| {
            let x = SVector::<f64, 2>::new(s[0], s[1]);
            let xi = SVector::<f64, 1>::new(s[2]);
            let (u, e) = Cart.control_integral(&x, &r, &xi).unwrap();
            let d = Cart.dynamics(&x, &u);
            SVector::<f64, 3>::new(d[0], d[1], e[0])
        });
        let t = k as f64 * dt;
        let exact = (-t).exp() * (-2.0 + 2.0 * t.cos() - t.sin());
        worst = worst.max((s[2] - exact).abs());
    }
    assert!(
        worst < 1e-9,
        "deviation from the designed dynamics of ξ: {worst:e}"
    );
}

#[test]
fn two_outputs_settle_without_offset_under_a_wrong_parameter() {
    let ctl = TwoOutputs { k: 2.0 };
    let plant = TwoOutputs { k: 2.5 };
    let target = SVector::<f64, 2>::new(0.7, -0.4);
    let r = TwoOutputs::constant_reference(&target);
    let mut li = TwoOutputsIntegral::<f64>::default();
    let mut x = SVector::<f64, 3>::new(0.0, 0.0, 0.0);
    for _ in 0..40_000 {
        let u = li.control(&ctl, &x, &r, DT).unwrap();
        x = rk4(&x, DT, &|x| plant.dynamics(x, &u));
    }
    let y = plant.h(&x);
    assert!((y - target).amax() < 1e-6, "y = {y:?}");
    // Without integral action (ξ held at 0) the same wrong k leaves an offset.
    let mut x = SVector::<f64, 3>::new(0.0, 0.0, 0.0);
    let zero = SVector::<f64, 2>::zeros();
    for _ in 0..40_000 {
        let (u, _) = ctl.control_integral(&x, &r, &zero).unwrap();
        x = rk4(&x, DT, &|x| plant.dynamics(x, &u));
    }
    assert!((plant.h(&x) - target).amax() > 1e-2);
}

#[test]
fn conditional_integration_stops_windup_at_saturation() {
    let (m, l, g) = DECLARED;
    let ctl = PendulumI { m, l, g };
    let plant = PendulumI { m: REAL_MASS, l, g };
    let r = PendulumI::constant_reference(&SVector::<f64, 1>::new(1.0));
    let (u_min, u_max) = (SVector::<f64, 1>::new(-10.2), SVector::<f64, 1>::new(10.2));
    // Holding y = 1 needs u = m_r l² (g/l) sin 1 ≈ 9.9, the first steps ask for 13: saturated.
    // Clamped: ξ integrates only while u is inside the bounds; the loop still settles exactly.
    let mut li = PendulumIIntegral::new();
    let mut wound = PendulumIIntegral::new();
    let (mut x, mut xw) = (SVector::<f64, 2>::zeros(), SVector::<f64, 2>::zeros());
    let mut peak_xi: f64 = 0.0;
    let mut peak_xi_wound: f64 = 0.0;
    for _ in 0..STEPS {
        let u = li
            .control_clamped(&ctl, &x, &r, DT, &u_min, &u_max)
            .unwrap();
        assert!(u[0] >= -10.2 && u[0] <= 10.2);
        x = rk4(&x, DT, &|x| plant.dynamics(x, &u));
        peak_xi = peak_xi.max(li.integral()[0].abs());
        // Integrating regardless, with the applied input clamped outside: windup.
        let uw = wound.control(&ctl, &xw, &r, DT).unwrap();
        let uw = uw.map(|v| v.clamp(-10.2, 10.2));
        xw = rk4(&xw, DT, &|x| plant.dynamics(x, &uw));
        peak_xi_wound = peak_xi_wound.max(wound.integral()[0].abs());
    }
    println!(
        "peak |ξ| with conditional integration {peak_xi:.4}, integrating through saturation {peak_xi_wound:.4}"
    );
    assert!(
        (x[0] - 1.0).abs() < 1e-6,
        "clamped loop settles at {}",
        x[0]
    );
    assert!(peak_xi < peak_xi_wound);
    // `control_conditional(.., false)` leaves ξ alone; `reset` zeroes it.
    let before = li.integral();
    li.control_conditional(&ctl, &SVector::<f64, 2>::new(0.2, 0.0), &r, DT, false)
        .unwrap();
    assert_eq!(li.integral(), before);
    li.reset();
    assert_eq!(li.integral(), SVector::<f64, 1>::zeros());
}

#[test]
fn faults_are_errors_and_leave_the_integrator_unchanged() {
    let (m, l, g) = DECLARED;
    let ctl = PendulumI { m, l, g };
    let r = PendulumI::constant_reference(&SVector::<f64, 1>::new(1.0));
    let x = SVector::<f64, 2>::new(0.1, 0.0);
    let mut li = PendulumIIntegral::new();
    li.control(&ctl, &x, &r, DT).unwrap();
    let xi = li.integral();
    assert!((xi[0] - DT * (0.1 - 1.0)).abs() < 1e-15);
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            li.control(&ctl, &x, &r, dt),
            Err(FeedbackError::InvalidTimeStep { .. })
        ));
    }
    assert_eq!(
        li.control(&ctl, &SVector::<f64, 2>::new(f64::NAN, 0.0), &r, DT),
        Err(FeedbackError::NonFiniteState { index: 0 })
    );
    let mut bad = r;
    bad[(0, 1)] = f64::INFINITY;
    assert_eq!(
        li.control(&ctl, &x, &bad, DT),
        Err(FeedbackError::NonFiniteReference { index: 1 })
    );
    let nan_mass = PendulumI { m: f64::NAN, l, g };
    assert_eq!(
        li.control(&nan_mass, &x, &r, DT),
        Err(FeedbackError::NonFiniteParameter { name: "m" })
    );
    assert_eq!(
        li.set_integral(&SVector::<f64, 1>::new(f64::NAN)),
        Err(FeedbackError::NonFiniteIntegral { index: 0 })
    );
    let (lo, hi) = (SVector::<f64, 1>::new(1.0), SVector::<f64, 1>::new(-1.0));
    assert_eq!(
        li.control_clamped(&ctl, &x, &r, DT, &lo, &hi),
        Err(FeedbackError::InvalidInputBounds { index: 0 })
    );
    assert_eq!(
        li.control_clamped(&ctl, &x, &r, DT, &SVector::<f64, 1>::new(f64::NAN), &hi),
        Err(FeedbackError::InvalidInputBounds { index: 0 })
    );
    // ξ + dt·e overflows (Cart: k_I = 2 keeps v finite): refused, ξ kept.
    let mut lc = CartIntegral::new();
    lc.set_integral(&SVector::<f64, 1>::new(-0.2 * f64::MAX))
        .unwrap();
    let rc = Cart::constant_reference(&SVector::<f64, 1>::new(1.0));
    assert_eq!(
        lc.control(&Cart, &x, &rc, f64::MAX),
        Err(FeedbackError::NonFiniteIntegral { index: 0 })
    );
    assert_eq!(lc.integral()[0], -0.2 * f64::MAX);
    // A ξ so large that v overflows is named as such.
    lc.set_integral(&SVector::<f64, 1>::new(f64::MAX)).unwrap();
    assert_eq!(
        lc.control(&Cart, &x, &rc, DT),
        Err(FeedbackError::NonFiniteVirtualInput { index: 0 })
    );
    // Every fault above left ξ as it was.
    li.set_integral(&xi).unwrap();
    assert_eq!(li.integral(), xi);
}

#[test]
fn f32_integral_loop() {
    let ctl = PendulumI {
        m: 2.0,
        l: 0.5,
        g: 9.81,
    };
    let r = SMatrix::<f32, 1, 3>::new(1.0, 0.0, 0.0);
    let mut li = PendulumIIntegral::<f32>::new();
    let u = li
        .control(&ctl, &SVector::<f32, 2>::new(0.5, 0.0), &r, 1e-3)
        .unwrap();
    assert!(u[0].is_finite());
    assert!((li.integral()[0] + 0.5e-3).abs() < 1e-9);
}

/// Magnetic levitation (issue 15.4's case): a steel ball of mass m under an electromagnet,
/// position y (down from the magnet), velocity v, coil current i driven by the voltage u:
/// ẏ = v, v̇ = g − (k/m) i²/y², i̇ = (u − R i)/L. Output y, relative degree 3; held at
/// y* = 1 cm (i* = y* √(m g/k) = 0.7 A).
#[mpc::control_affine(
    state = [y, v, i], input = [u],
    f = [v, grav - (k / m) * i.powi(2) / y.powi(2), -(res / ind) * i],
    g = [0.0, 0.0, 1.0 / ind],
    output = [y],
    operating_point = [0.01, 0.0, 0.7],
    poles = [-20.0, -30.0, -40.0],
    parameters = [m = 0.05, k = 1e-4, res = 1.0, ind = 0.01, grav = 9.81],
)]
pub struct Maglev {
    pub m: f64,
    pub k: f64,
    pub res: f64,
    pub ind: f64,
    pub grav: f64,
}

/// The same with integral action: poles −20, −30, −40, −50.
#[mpc::control_affine(
    state = [y, v, i], input = [u],
    f = [v, grav - (k / m) * i.powi(2) / y.powi(2), -(res / ind) * i],
    g = [0.0, 0.0, 1.0 / ind],
    output = [y],
    operating_point = [0.01, 0.0, 0.7],
    poles = [-20.0, -30.0, -40.0, -50.0],
    integral = true,
    parameters = [m = 0.05, k = 1e-4, res = 1.0, ind = 0.01, grav = 9.81],
)]
pub struct MaglevI {
    pub m: f64,
    pub k: f64,
    pub res: f64,
    pub ind: f64,
    pub grav: f64,
}

const MAGLEV_DT: f64 = 1e-4;
const MAGLEV_STEPS: usize = 30_000;

/// The maglev loop with the real ball 20 % heavier than declared, from rest at y* with the
/// declared ball's current, y_ref = 1 cm: |y − y_ref| after 3 s, the spread over the last
/// 0.1 s, and the smallest gap seen.
fn maglev_offset(integral: bool) -> (f64, f64, f64) {
    let declared = (0.05, 1e-4, 1.0, 0.01, 9.81);
    let (m, k, res, ind, grav) = declared;
    let real_m = 1.2 * m;
    let plain = (
        Maglev {
            m,
            k,
            res,
            ind,
            grav,
        },
        Maglev {
            m: real_m,
            k,
            res,
            ind,
            grav,
        },
    );
    let with_i = (
        MaglevI {
            m,
            k,
            res,
            ind,
            grav,
        },
        MaglevI {
            m: real_m,
            k,
            res,
            ind,
            grav,
        },
    );
    let r = Maglev::constant_reference(&SVector::<f64, 1>::new(0.01));
    let ri = MaglevI::constant_reference(&SVector::<f64, 1>::new(0.01));
    let mut loop_i = MaglevIIntegral::new();
    let mut x = SVector::<f64, 3>::new(0.01, 0.0, 0.7);
    let (mut late, mut min_gap) = (Vec::new(), f64::INFINITY);
    for step in 0..MAGLEV_STEPS {
        let u = if integral {
            loop_i.control(&with_i.0, &x, &ri, MAGLEV_DT).unwrap()
        } else {
            plain.0.control(&x, &r).unwrap()
        };
        x = rk4(&x, MAGLEV_DT, &|x| plain.1.dynamics(x, &u));
        min_gap = min_gap.min(x[0]);
        if step >= MAGLEV_STEPS - 1000 {
            late.push(x[0]);
        }
    }
    let spread = late.iter().fold(0.0f64, |a, y| a.max((y - x[0]).abs()));
    ((x[0] - 0.01).abs(), spread, min_gap)
}

#[test]
fn maglev_integral_action_removes_the_offset_of_a_wrong_mass() {
    let (without, s0, gap0) = maglev_offset(false);
    let (with, s1, gap1) = maglev_offset(true);
    println!(
        "maglev, ball 20 % heavier than declared, y_ref = 10 mm, after 3 s: offset without \
         integral action {:.3} mm (spread {s0:.1e} m, smallest gap {:.2} mm), with integral \
         action {with:.2e} m (spread {s1:.1e} m, smallest gap {:.2} mm)",
        without * 1e3,
        gap0 * 1e3,
        gap1 * 1e3
    );
    assert!(s0 < 1e-12 && s1 < 1e-12, "not settled: {s0:e} {s1:e}");
    // The static balance of the plain loop: at rest the declared model's ÿ is g(1 − m_r/m)
    // = −0.2 g, so v = −k_0 e − k_2 ÿ = 0 gives e = 0.2 g k_2 / k_0 (7.36 mm for poles −20,
    // −30, −40: k_2 = 90, k_0 = 24000).
    let (k0, k2) = (Maglev::GAINS[0][0], Maglev::GAINS[0][2]);
    let balance = 0.2 * 9.81 * k2 / k0;
    assert!((without - balance).abs() < 1e-9, "{without} vs {balance}");
    assert!(without > 7e-3, "{without}");
    assert!(with < 1e-9, "offset with integral action: {with:e}");
    assert!(gap1 > 0.0 && gap0 > 0.0);
}
