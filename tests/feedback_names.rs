//! Odd but valid names give the same numbers and no warnings: one model declared three times,
//! with plain names, with names the generated code also uses (`x`, `v`, `z`, `T`) or raw
//! identifiers, and with unicode and case-colliding names (`x`/`X`, `λ`/`Λ`), in f64 and f32;
//! uppercase parameters (`M`, `L`); raw and case-colliding struct names with `self_check` in
//! both macros. The crate is compiled with `#![deny(warnings)]`, so any warning from generated
//! code fails the build. Also the run-time causes of faults (`control` on a finite state whose
//! normal form or outer loop overflows) and the relative singularity rule.
#![deny(warnings)]

use mpc::feedback::FeedbackError;
use mpc::{SMatrix, SVector};

#[mpc::control_affine(
    state = [x1, x2, x3], input = [u1, u2],
    f = [x2 + x1 * x1, -(g / l) * x1.sin() - c * x2 + x3, -x3 * x1.cos()],
    g = [[0.0, 0.0], [1.0 / (m * l.powi(2)), 0.1], [0.2 * x1.cos(), 1.0]],
    output = [x1, x3],
    poles = [[-2.0, -3.0], [-1.0]],
    parameters = [m = 2.0, l = 0.5, g = 9.81, c = 0.3],
    self_check = true,
)]
pub struct Plain {
    pub m: f64,
    pub l: f64,
    pub g: f64,
    pub c: f64,
}

// States named like the generated functions' arguments, a raw identifier, the type parameter.
#[mpc::control_affine(
    state = [v, r#fn, x], input = [u, y_ref],
    f = [r#fn + v * v, -(T / L) * v.sin() - z * r#fn + x, -x * v.cos()],
    g = [[0.0, 0.0], [1.0 / (M * L.powi(2)), 0.1], [0.2 * v.cos(), 1.0]],
    output = [v, x],
    poles = [[-2.0, -3.0], [-1.0]],
    parameters = [M = 2.0, L = 0.5, T = 9.81, z = 0.3],
    self_check = true,
)]
#[allow(non_snake_case)]
pub struct Shadowing {
    pub M: f64,
    pub L: f64,
    pub T: f64,
    pub z: f64,
}

// Unicode and case collisions.
#[mpc::control_affine(
    state = [θ, x, X], input = [τ, Τ2],
    f = [x + θ * θ, -(μ / Λ) * θ.sin() - λ * x + X, -X * θ.cos()],
    g = [[0.0, 0.0], [1.0 / (M * Λ.powi(2)), 0.1], [0.2 * θ.cos(), 1.0]],
    output = [θ, X],
    poles = [[-2.0, -3.0], [-1.0]],
    parameters = [M = 2.0, Λ = 0.5, μ = 9.81, λ = 0.3],
    self_check = true,
)]
#[allow(non_snake_case)]
pub struct Ωmega {
    pub M: f64,
    pub Λ: f64,
    pub μ: f64,
    pub λ: f64,
}

const PLAIN: Plain = Plain {
    m: 2.0,
    l: 0.5,
    g: 9.81,
    c: 0.3,
};
const SHADOWING: Shadowing = Shadowing {
    M: 2.0,
    L: 0.5,
    T: 9.81,
    z: 0.3,
};
const OMEGA: Ωmega = Ωmega {
    M: 2.0,
    Λ: 0.5,
    μ: 9.81,
    λ: 0.3,
};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Every generated function of one model at (x, u, v, y_ref), as one list of numbers.
macro_rules! all_outputs {
    ($model:expr, $t:ty, $x:expr, $u:expr, $v:expr, $r:expr) => {{
        let m = &$model;
        let x: SVector<$t, 3> = $x;
        let (u, v): (SVector<$t, 2>, SVector<$t, 2>) = ($u, $v);
        let r: SMatrix<$t, 2, 3> = $r;
        let mut out: Vec<$t> = Vec::new();
        out.extend(m.f(&x).iter());
        out.extend(m.g(&x).iter());
        out.extend(m.h(&x).iter());
        out.extend(m.dynamics(&x, &u).iter());
        out.extend(m.normal_form(&x).iter());
        out.extend(m.lie_f_r(&x).iter());
        out.extend(m.decoupling_matrix(&x).iter());
        out.extend(m.linearizing_control(&x, &v).unwrap().iter());
        out.extend(m.outer_loop(&m.normal_form(&x), &r).iter());
        out.extend(m.control(&x, &r).unwrap().iter());
        out
    }};
}

#[test]
fn odd_names_give_the_same_numbers_as_plain_ones() {
    let mut rng = Rng(7);
    for _ in 0..200 {
        let x = SVector::<f64, 3>::from_fn(|_, _| rng.next());
        let u = SVector::<f64, 2>::from_fn(|_, _| rng.next());
        let v = SVector::<f64, 2>::from_fn(|_, _| rng.next());
        let r = SMatrix::<f64, 2, 3>::from_fn(|_, _| rng.next());
        let plain = all_outputs!(PLAIN, f64, x, u, v, r);
        assert_eq!(plain, all_outputs!(SHADOWING, f64, x, u, v, r), "at {x:?}");
        assert_eq!(plain, all_outputs!(OMEGA, f64, x, u, v, r), "at {x:?}");
        let (xf, uf, vf, rf) = (
            x.cast::<f32>(),
            u.cast::<f32>(),
            v.cast::<f32>(),
            r.cast::<f32>(),
        );
        let plain32 = all_outputs!(PLAIN, f32, xf, uf, vf, rf);
        assert_eq!(plain32, all_outputs!(SHADOWING, f32, xf, uf, vf, rf));
        assert_eq!(plain32, all_outputs!(OMEGA, f32, xf, uf, vf, rf));
        // And the plain law is right: y1'' = v1, y2' = v2.
        let ul = PLAIN.linearizing_control(&x, &v).unwrap();
        let d = PLAIN.dynamics(&x, &ul);
        let ydd = d[1] + 2.0 * x[0] * d[0];
        assert!(
            (ydd - v[0]).abs() < 1e-9 * (1.0 + ul.norm()),
            "{ydd} vs {}",
            v[0]
        );
        assert!((d[2] - v[1]).abs() < 1e-9 * (1.0 + ul.norm()));
    }
    assert_eq!(Shadowing::RELATIVE_DEGREE, [2, 1]);
    assert_eq!(Ωmega::GAINS, Plain::GAINS);
}

// Raw and case-colliding struct names with `self_check`, in both macros and stacked.
#[mpc::control_affine(
    state = [x1], input = [u], f = [-x1], g = [1.0], output = [x1], poles = [-1.0],
    self_check = true,
)]
pub struct r#Loop;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = 5, self_check = true,
)]
pub struct r#Osc;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = 5, self_check = true,
)]
pub struct Plant;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = 5, self_check = true,
)]
#[allow(clippy::upper_case_acronyms)]
pub struct PLANT;

#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    operating_point = [0.0, 0.0], poles = [-1.0, -2.0], self_check = true,
)]
#[mpc::linear_mpc(
    sample_time = 0.1, q = diag(1.0, 1.0), r = [[0.1]], horizon = 5, self_check = true,
)]
pub struct Pend;

#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    operating_point = [0.0, 0.0], poles = [-1.0, -2.0], self_check = true,
)]
#[mpc::linear_mpc(
    sample_time = 0.1, q = diag(1.0, 1.0), r = [[0.1]], horizon = 5, self_check = true,
)]
#[allow(clippy::upper_case_acronyms)]
pub struct PEND;

#[test]
fn raw_and_case_colliding_struct_names_expand() {
    let x = SVector::<f64, 1>::new(0.5);
    assert_eq!(
        r#Loop.linearizing_control(&x, &SVector::<f64, 1>::new(1.0)),
        Ok(SVector::<f64, 1>::new(1.5))
    );
    let mut a = OscMpc::<f64>::new();
    let mut b = PlantMpc::<f64>::new();
    let mut c = PLANTMpc::<f64>::new();
    let (sa, sb, sc) = (
        a.step(&[1.0, 0.0]).unwrap(),
        b.step(&[1.0, 0.0]).unwrap(),
        c.step(&[1.0, 0.0]).unwrap(),
    );
    assert_eq!((sa.u, sb.u), (sc.u, sc.u));
    let mut p = PendMpc::<f64>::new();
    let mut q = PENDMpc::<f64>::new();
    assert_eq!(
        p.step(&[0.1, 0.0]).unwrap().u,
        q.step(&[0.1, 0.0]).unwrap().u
    );
}

#[test]
fn control_names_the_overflow_not_the_reference() {
    let r = SMatrix::<f64, 2, 3>::zeros();
    // z2 = x2 + x1² overflows.
    assert_eq!(
        PLAIN.control(&SVector::<f64, 3>::new(1e200, 0.3, 0.0), &r),
        Err(FeedbackError::NonFiniteNormalForm { index: 1 })
    );
    // z is finite, v1 = −6 z1 − 5 z2 is not.
    assert_eq!(
        PLAIN.control(&SVector::<f64, 3>::new(0.3, 1e308, 0.0), &r),
        Err(FeedbackError::NonFiniteVirtualInput { index: 0 })
    );
    // A parameter is checked before z is computed.
    let bad = Plain {
        m: f64::NAN,
        ..PLAIN
    };
    assert_eq!(
        bad.control(&SVector::<f64, 3>::new(0.3, 0.0, 0.0), &r),
        Err(FeedbackError::NonFiniteParameter { name: "m" })
    );
    // The reference keeps its own error.
    let mut rn = r;
    rn[(1, 0)] = f64::NAN;
    assert_eq!(
        PLAIN.control(&SVector::<f64, 3>::new(0.3, 0.0, 0.0), &rn),
        Err(FeedbackError::NonFiniteReference { index: 1 })
    );
}

/// ẋ = −x + 1e-10·u: a tiny constant input gain is a scale, not a singularity.
#[mpc::control_affine(
    state = [x1], input = [u], f = [-x1], g = [1e-10], output = [x1],
    operating_point = [0.0], poles = [-1.0],
)]
pub struct TinyGain;

/// ẋ1 = a sin x2, ẋ2 = −x1² + u, y = x1: A(x) = a cos x2, singular on x2 = π/2.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [a * x2.sin(), -x1.powi(2)], g = [0.0, 1.0], output = [x1],
)]
pub struct SinGain {
    pub a: f64,
}

#[test]
fn the_singularity_rule_is_relative_to_the_magnitudes() {
    let mut rng = Rng(3);
    for _ in 0..200 {
        let x = SVector::<f64, 1>::new(rng.next() * 10.0);
        let v = SVector::<f64, 1>::new(rng.next());
        let u = TinyGain.linearizing_control(&x, &v).unwrap();
        assert!((TinyGain.dynamics(&x, &u)[0] - v[0]).abs() < 1e-6);
    }
    // cos(π/2) = 6e-17 in f64: refused at run time for any a (and at compile time as an
    // operating point, tests/ui/decoupling_singular_by_rounding.rs).
    for a in [1e-6, 1.0, 1e6] {
        let m = SinGain { a };
        let at = SVector::<f64, 2>::new(0.0, core::f64::consts::FRAC_PI_2);
        match m.linearizing_control(&at, &SVector::<f64, 1>::new(1.0)) {
            Err(FeedbackError::SingularDecoupling { ratio, .. }) => assert!(ratio.abs() < 1e-15),
            other => panic!("{other:?}"),
        }
        let ok = SVector::<f64, 2>::new(0.0, 1.0);
        assert!(
            m.linearizing_control(&ok, &SVector::<f64, 1>::new(1.0))
                .is_ok()
        );
    }
}

// A struct named like the generated functions' type parameter (in its own module: a unit
// struct `T` in scope would make the parameter `T` above a pattern, rustc's error on that token).
mod named_t {
    #[mpc::control_affine(
        state = [x1], input = [u], f = [-x1], g = [2.0], output = [x1], poles = [-1.0],
        self_check = true,
    )]
    pub struct T;
}

#[test]
fn a_struct_named_t_keeps_its_numbers() {
    use named_t::T;
    let x = SVector::<f64, 1>::new(0.5);
    let u = T
        .linearizing_control(&x, &SVector::<f64, 1>::new(1.0))
        .unwrap();
    assert_eq!(u[0], 0.75);
    let r = T::constant_reference(&SVector::<f64, 1>::new(0.0));
    assert_eq!(T.control(&x, &r).unwrap()[0], 0.0);
}
