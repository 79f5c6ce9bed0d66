//! The generated Lie derivatives against forward-mode automatic differentiation with num-dual,
//! run through the generated f and g themselves: the generated items are generic over
//! `T: Real`, so they evaluate on dual numbers, and d/dt z along ẋ = f(x) + g(x)u is the dual
//! part of normal_form(x + ε·ẋ). It must equal the next normal-form coordinate, and at the top
//! of each chain b(x) + A(x)u (the relative-degree identity y^(r) = L_f^r h + L_g L_f^(r−1) h·u).

#[path = "feedback_models.rs"]
mod models;

use models::*;
use nalgebra::SVector;
use num_dual::{Dual64, DualNum};
use num_traits::{Float, Num, NumCast, One, ToPrimitive, Zero};
use std::num::FpCategory;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, Sub, SubAssign};

/// num-dual's `Dual64` made a `Real` (a local newtype: the traits are foreign).
#[derive(Clone, Copy, Debug, PartialEq)]
struct D(Dual64);

impl Default for D {
    fn default() -> D {
        c(0.0)
    }
}

impl PartialOrd for D {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        self.0.re.partial_cmp(&o.0.re)
    }
}
macro_rules! bin {
    ($tr:ident, $f:ident, $as:ident, $fa:ident, $op:tt) => {
        impl $tr for D {
            type Output = D;
            fn $f(self, o: D) -> D {
                D(self.0 $op o.0)
            }
        }
        impl $as for D {
            fn $fa(&mut self, o: D) {
                *self = *self $op o;
            }
        }
    };
}
bin!(Add, add, AddAssign, add_assign, +);
bin!(Sub, sub, SubAssign, sub_assign, -);
bin!(Mul, mul, MulAssign, mul_assign, *);
bin!(Div, div, DivAssign, div_assign, /);
impl Rem for D {
    type Output = D;
    fn rem(self, o: D) -> D {
        D(Dual64::new(self.0.re % o.0.re, self.0.eps))
    }
}
impl Neg for D {
    type Output = D;
    fn neg(self) -> D {
        D(-self.0)
    }
}
impl Zero for D {
    fn zero() -> D {
        D(Dual64::new(0.0, 0.0))
    }
    fn is_zero(&self) -> bool {
        self.0.re == 0.0 && self.0.eps == 0.0
    }
}
impl One for D {
    fn one() -> D {
        D(Dual64::new(1.0, 0.0))
    }
}
impl Num for D {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, r: u32) -> Result<D, Self::FromStrRadixErr> {
        f64::from_str_radix(s, r).map(c)
    }
}
impl ToPrimitive for D {
    fn to_i64(&self) -> Option<i64> {
        self.0.re.to_i64()
    }
    fn to_u64(&self) -> Option<u64> {
        self.0.re.to_u64()
    }
    fn to_f64(&self) -> Option<f64> {
        Some(self.0.re)
    }
}
impl NumCast for D {
    fn from<N: ToPrimitive>(n: N) -> Option<D> {
        n.to_f64().map(c)
    }
}
fn c(v: f64) -> D {
    D(Dual64::new(v, 0.0))
}
macro_rules! un {
    ($($f:ident),*) => { $(fn $f(self) -> D { D(DualNum::$f(&self.0)) })* };
}
impl Float for D {
    un!(
        sqrt, exp, exp2, ln, log2, log10, cbrt, sin, cos, tan, asin, acos, atan, exp_m1, ln_1p,
        sinh, cosh, tanh, asinh, acosh, atanh, recip
    );
    fn nan() -> D {
        c(f64::NAN)
    }
    fn infinity() -> D {
        c(f64::INFINITY)
    }
    fn neg_infinity() -> D {
        c(f64::NEG_INFINITY)
    }
    fn neg_zero() -> D {
        c(-0.0)
    }
    fn min_value() -> D {
        c(f64::MIN)
    }
    fn min_positive_value() -> D {
        c(f64::MIN_POSITIVE)
    }
    fn max_value() -> D {
        c(f64::MAX)
    }
    fn is_nan(self) -> bool {
        self.0.re.is_nan() || self.0.eps.is_nan()
    }
    fn is_infinite(self) -> bool {
        self.0.re.is_infinite() || self.0.eps.is_infinite()
    }
    fn is_finite(self) -> bool {
        self.0.re.is_finite() && self.0.eps.is_finite()
    }
    fn is_normal(self) -> bool {
        self.0.re.is_normal()
    }
    fn classify(self) -> FpCategory {
        self.0.re.classify()
    }
    fn floor(self) -> D {
        c(self.0.re.floor())
    }
    fn ceil(self) -> D {
        c(self.0.re.ceil())
    }
    fn round(self) -> D {
        c(self.0.re.round())
    }
    fn trunc(self) -> D {
        c(self.0.re.trunc())
    }
    fn fract(self) -> D {
        D(Dual64::new(self.0.re.fract(), self.0.eps))
    }
    fn abs(self) -> D {
        if self.0.re < 0.0 { -self } else { self }
    }
    fn signum(self) -> D {
        c(self.0.re.signum())
    }
    fn is_sign_positive(self) -> bool {
        self.0.re.is_sign_positive()
    }
    fn is_sign_negative(self) -> bool {
        self.0.re.is_sign_negative()
    }
    fn mul_add(self, a: D, b: D) -> D {
        self * a + b
    }
    fn powi(self, n: i32) -> D {
        D(DualNum::powi(&self.0, n))
    }
    fn powf(self, n: D) -> D {
        if n.0.eps == 0.0 {
            D(DualNum::powf(&self.0, n.0.re))
        } else {
            (self.ln() * n).exp()
        }
    }
    fn log(self, b: D) -> D {
        self.ln() / b.ln()
    }
    fn max(self, o: D) -> D {
        if self.0.re >= o.0.re { self } else { o }
    }
    fn min(self, o: D) -> D {
        if self.0.re <= o.0.re { self } else { o }
    }
    fn abs_sub(self, o: D) -> D {
        if self.0.re > o.0.re {
            self - o
        } else {
            D::zero()
        }
    }
    fn hypot(self, o: D) -> D {
        (self * self + o * o).sqrt()
    }
    fn atan2(self, o: D) -> D {
        D(DualNum::atan2(&self.0, o.0))
    }
    fn sin_cos(self) -> (D, D) {
        (self.sin(), self.cos())
    }
    fn integer_decode(self) -> (u64, i16, i8) {
        self.0.re.integer_decode()
    }
}
impl mpc::Real for D {
    fn lit(v: f64) -> D {
        c(v)
    }
    fn to_f64_lossless(self) -> f64 {
        self.0.re
    }
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

macro_rules! check_model {
    ($name:ident, $model:expr, $t:ty, $n:literal, $m:literal, $z:literal) => {
        #[test]
        fn $name() {
            let model = $model;
            let r = <$t>::RELATIVE_DEGREE;
            let mut rng = Rng(0x1234_5678_9abc_def1);
            for _ in 0..300 {
                let x = SVector::<f64, $n>::from_fn(|_, _| rng.next());
                let u = SVector::<f64, $m>::from_fn(|_, _| rng.next());
                let xd = model.dynamics(&x, &u);
                let xdual = SVector::<D, $n>::from_fn(|i, _| D(Dual64::new(x[i], xd[i])));
                let zd: SVector<D, $z> = model.normal_form(&xdual);
                let z = model.normal_form(&x);
                let top = model.lie_f_r(&x) + model.decoupling_matrix(&x) * u;
                let mut k0 = 0;
                for i in 0..$m {
                    for k in 0..r[i] {
                        let want = if k + 1 < r[i] { z[k0 + k + 1] } else { top[i] };
                        let got = zd[k0 + k].0.eps;
                        assert!(
                            (got - want).abs() <= 1e-10 * (1.0 + want.abs()),
                            "d/dt z[{}]: dual {got}, generated {want}",
                            k0 + k
                        );
                        // The real part is the f64 evaluation.
                        assert_eq!(zd[k0 + k].0.re, z[k0 + k]);
                    }
                    k0 += r[i];
                }
            }
        }
    };
}

check_model!(predator_prey, PredatorPrey, PredatorPrey, 2, 1, 2);
check_model!(pendulum, PENDULUM, Pendulum, 2, 1, 2);
check_model!(companion, COMPANION, Companion3, 3, 1, 3);
check_model!(ball_beam, BALL_BEAM, BallBeam, 4, 1, 3);
check_model!(two_link_general, ARM, TwoLinkArm, 4, 2, 4);
check_model!(two_link_mechanical, ARM_MECH, TwoLinkArmMechanical, 4, 2, 4);
