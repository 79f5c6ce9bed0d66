//! Deep chains of nested sin/exp/tanh (issue 11, item 13). rustc once died on the
//! relative-degree-8 chain (a stack overflow in LLVM's debug info, ~3,800 chained lets): its
//! symbolic derivatives grow about 3× per order. With `derivatives = auto` (the default) z = Φ(x)
//! and b(x) are emitted in Taylor mode above `analyse::lie::TAYLOR_ABOVE` operations, a program
//! whose code does not grow with the order; the chains of degree 8 and 10 build under the
//! default test profile (with debug info), the Taylor-mode law equals the symbolic one, and it
//! puts the output on the designed error dynamics.

#[mpc::control_affine(state = [x1, x2, x3, x4, x5, x6, x7, x8], input = [u], f = [x2 + 0.1 * (x1.sin() * 0.0.exp()).tanh(), x3 + 0.1 * (x2.sin() * x1.exp()).tanh(), x4 + 0.1 * (x3.sin() * x2.exp()).tanh(), x5 + 0.1 * (x4.sin() * x3.exp()).tanh(), x6 + 0.1 * (x5.sin() * x4.exp()).tanh(), x7 + 0.1 * (x6.sin() * x5.exp()).tanh(), x8 + 0.1 * (x7.sin() * x6.exp()).tanh(), 0.1 * (x8.sin() * x7.exp()).tanh()], g = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], output = [x1], poles = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0])]
pub struct Chain8;

#[test]
fn the_law_of_a_relative_degree_8_chain_is_finite_and_exact() {
    use mpc::SVector;
    assert_eq!(Chain8::RELATIVE_DEGREE, [8]);
    let x = SVector::<f64, 8>::from_fn(|i, _| {
        0.05 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 }
    });
    let v = SVector::<f64, 1>::new(0.3);
    let u = Chain8.linearizing_control(&x, &v).expect("defined at x");
    // y^(8) = L_f^8 h + L_g L_f^7 h u = v: check with the emitted pieces.
    let lf = Chain8.lie_f_r(&x);
    let a = Chain8.decoupling_matrix(&x);
    let y8 = lf[0] + a[(0, 0)] * u[0];
    assert!(
        (y8 - 0.3).abs() < 1e-9 * (1.0 + lf[0].abs()),
        "y^(8) = {y8}"
    );
    assert!(u[0].is_finite());
}

/// The same chain with the symbolic expressions emitted (9,800 operations, within
/// `MAX_EMITTED_OPS`): the reference for the Taylor-mode one.
#[mpc::control_affine(state = [x1, x2, x3, x4, x5, x6, x7, x8], input = [u], f = [x2 + 0.1 * (x1.sin() * 0.0.exp()).tanh(), x3 + 0.1 * (x2.sin() * x1.exp()).tanh(), x4 + 0.1 * (x3.sin() * x2.exp()).tanh(), x5 + 0.1 * (x4.sin() * x3.exp()).tanh(), x6 + 0.1 * (x5.sin() * x4.exp()).tanh(), x7 + 0.1 * (x6.sin() * x5.exp()).tanh(), x8 + 0.1 * (x7.sin() * x6.exp()).tanh(), 0.1 * (x8.sin() * x7.exp()).tanh()], g = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], output = [x1], poles = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0], derivatives = symbolic)]
pub struct Chain8Symbolic;

/// Relative degree 10: its symbolic derivatives (163,000 operations) were refused before Taylor mode.
#[mpc::control_affine(state = [x1, x2, x3, x4, x5, x6, x7, x8, x9, x10], input = [u], f = [x2 + 0.1 * (x1.sin() * 0.0.exp()).tanh(), x3 + 0.1 * (x2.sin() * x1.exp()).tanh(), x4 + 0.1 * (x3.sin() * x2.exp()).tanh(), x5 + 0.1 * (x4.sin() * x3.exp()).tanh(), x6 + 0.1 * (x5.sin() * x4.exp()).tanh(), x7 + 0.1 * (x6.sin() * x5.exp()).tanh(), x8 + 0.1 * (x7.sin() * x6.exp()).tanh(), x9 + 0.1 * (x8.sin() * x7.exp()).tanh(), x10 + 0.1 * (x9.sin() * x8.exp()).tanh(), 0.1 * (x10.sin() * x9.exp()).tanh()], g = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], output = [x1], poles = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0, -9.0, -10.0])]
pub struct Chain10;

fn state<const N: usize>(seed: u64) -> mpc::SVector<f64, N> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    mpc::SVector::<f64, N>::from_fn(|_, _| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    })
}

#[test]
fn taylor_mode_equals_the_symbolic_derivatives() {
    let mut worst = 0.0f64;
    for seed in 0..200 {
        let x = state::<8>(seed);
        let (zt, zs) = (Chain8.normal_form(&x), Chain8Symbolic.normal_form(&x));
        let (bt, bs) = (Chain8.lie_f_r(&x), Chain8Symbolic.lie_f_r(&x));
        for (a, b) in zt.iter().chain(bt.iter()).zip(zs.iter().chain(bs.iter())) {
            let d = (a - b).abs() / (1.0 + b.abs());
            worst = worst.max(d);
        }
        let v = mpc::SVector::<f64, 1>::new(0.3);
        let (ut, us) = (
            Chain8.linearizing_control(&x, &v).unwrap(),
            Chain8Symbolic.linearizing_control(&x, &v).unwrap(),
        );
        worst = worst.max((ut[0] - us[0]).abs() / (1.0 + us[0].abs()));
    }
    eprintln!("largest relative difference, Taylor vs symbolic: {worst:.2e}");
    assert!(worst < 1e-12, "{worst}");
}

/// L_f^k h of the degree-10 chain against finite differences of the degree-9 coordinate along f:
/// L_f^(k+1) h(x) = ∇(L_f^k h)(x)·f(x), central differences of the emitted z.
#[test]
fn the_relative_degree_10_chain_builds_and_its_derivatives_are_consistent() {
    assert_eq!(Chain10::RELATIVE_DEGREE, [10]);
    for seed in 0..20 {
        let x = state::<10>(seed) * 0.5;
        let z = Chain10.normal_form(&x);
        let b = Chain10.lie_f_r(&x);
        let f = Chain10.f(&x);
        let h = 1e-6;
        let zp = Chain10.normal_form(&(x + f * h));
        let zm = Chain10.normal_form(&(x - f * h));
        for k in 0..9 {
            let d = (zp[k] - zm[k]) / (2.0 * h);
            assert!(
                (d - z[k + 1]).abs() < 1e-6 * (1.0 + z[k + 1].abs()),
                "k = {k}: {d} vs {}",
                z[k + 1]
            );
        }
        let d = (zp[9] - zm[9]) / (2.0 * h);
        assert!(
            (d - b[0]).abs() < 1e-6 * (1.0 + b[0].abs()),
            "b: {d} vs {}",
            b[0]
        );
        let u = Chain10
            .linearizing_control(&x, &mpc::SVector::<f64, 1>::new(0.1))
            .unwrap();
        assert!(u[0].is_finite());
    }
}

/// Every function of the engine and parameters, Taylor mode against symbolic, on a model of
/// relative degree 3: one declaration, forced into each mode by `derivatives`.
macro_rules! every_function {
    ($(#[$doc:meta])* $name:ident, $mode:ident $(, $extra:ident = $value:tt)*) => {
        $(#[$doc])*
        #[mpc::control_affine(
            state = [x1, x2, x3], input = [u],
            f = [x2 + a * x1.sin(), x3 + 0.1 * (x2 * x2 + 2.0).ln() + (x1 * x1 + 1.0).sqrt() - 0.1 * (x1 + 3.0).abs(), -b * x3 + x2.atan2(2.0 + x1.cos()) + (1.0 + x1 * x1).powf(1.5) / (3.0 + x2.tanh()) + (0.3 * x2).tan()],
            g = [0.0, 0.0, 1.0 + 0.1 * x1 * x1],
            output = [x1 + 0.2 * x1.exp()],
            parameters = [a = 0.5, b = 2.0],
            derivatives = $mode
            $(, $extra = $value)*
        )]
        pub struct $name {
            pub a: f64,
            pub b: f64,
        }
    };
}

every_function!(
    /// In Taylor mode, with the emitted self-check module.
    EveryFunction, taylor, self_check = true
);
every_function!(
    /// With the symbolic expressions: the reference.
    EveryFunctionSymbolic, symbolic
);

#[test]
fn taylor_mode_with_parameters_and_every_function() {
    assert_eq!(EveryFunction::RELATIVE_DEGREE, [3]);
    let (t, s) = (
        EveryFunction { a: 0.7, b: 1.3 },
        EveryFunctionSymbolic { a: 0.7, b: 1.3 },
    );
    let mut worst = 0.0f64;
    let mut worst32 = 0.0f64;
    for seed in 0..200 {
        let x = state::<3>(seed);
        let v = mpc::SVector::<f64, 1>::new(0.2);
        let pairs = [(t.normal_form(&x), s.normal_form(&x))];
        for (a, b) in pairs.iter().flat_map(|(a, b)| a.iter().zip(b.iter())) {
            worst = worst.max((a - b).abs() / (1.0 + b.abs()));
        }
        let (bt, bs) = (t.lie_f_r(&x)[0], s.lie_f_r(&x)[0]);
        worst = worst.max((bt - bs).abs() / (1.0 + bs.abs()));
        let (ut, us) = (t.linearizing_control(&x, &v), s.linearizing_control(&x, &v));
        match (ut, us) {
            (Ok(ut), Ok(us)) => worst = worst.max((ut[0] - us[0]).abs() / (1.0 + us[0].abs())),
            (ut, us) => assert_eq!(ut.is_ok(), us.is_ok(), "{ut:?} vs {us:?}"),
        }
        // f32: the same program in single precision.
        let b32 = t.lie_f_r(&x.cast::<f32>())[0] as f64;
        worst32 = worst32.max((b32 - bs).abs() / (1.0 + bs.abs()));
    }
    eprintln!("Taylor vs symbolic: {worst:.2e} (f64), {worst32:.2e} (f32)");
    assert!(worst < 1e-12, "{worst}");
    assert!(worst32 < 1e-4, "{worst32}");
}
