// Odd but valid names compile without a single warning (`deny(warnings)`) and give the numbers
// of plain names: uppercase, unicode and raw identifiers, names the generated code also uses,
// raw and case-colliding struct names, both macros with `self_check`.
#![deny(warnings)]

use mpc::__private::nalgebra::SVector;

#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()], g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1], poles = [-2.0, -3.0], parameters = [m = 2.0, l = 0.5, g = 9.81],
    self_check = true,
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

#[mpc::control_affine(
    state = [θ, r#fn], input = [v],
    f = [r#fn, -(λ / L) * θ.sin()], g = [0.0, 1.0 / (M * L.powi(2))],
    output = [θ], poles = [-2.0, -3.0], parameters = [M = 2.0, L = 0.5, λ = 9.81],
    self_check = true,
)]
#[allow(non_snake_case)]
pub struct r#PENDULUM {
    pub M: f64,
    pub L: f64,
    pub λ: f64,
}

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = 5, self_check = true,
)]
pub struct r#Osc;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = 5, self_check = true,
)]
#[allow(clippy::upper_case_acronyms)]
pub struct OSC;

fn main() {
    let a = Pendulum { m: 2.0, l: 0.5, g: 9.81 };
    let b = PENDULUM { M: 2.0, L: 0.5, λ: 9.81 };
    let x = SVector::<f64, 2>::new(0.3, -0.2);
    let r = Pendulum::constant_reference(&SVector::<f64, 1>::new(0.1));
    assert_eq!(a.control(&x, &r), b.control(&x, &r));
    assert!(a.control(&x, &r).is_ok());
    let (mut c, mut d) = (OscMpc::<f64>::new(), OSCMpc::<f64>::new());
    assert_eq!(c.step(&[1.0, 0.0]).unwrap().u, d.step(&[1.0, 0.0]).unwrap().u);
}
