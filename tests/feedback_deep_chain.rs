//! A relative-degree-8 chain with nested sin/exp/tanh (issue 11, item 13): rustc once died on
//! it (a stack overflow in LLVM's debug info, ~3,800 chained lets); it builds under the default
//! test profile (with debug info), and its law puts the output on the designed error dynamics.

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
