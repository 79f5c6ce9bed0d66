//! The companion form (2.146) with n = 3 and parameters a0, a1, a2: the law cancels the
//! dynamics, u = a0 x1 + a1 x2 + a2 x3 + v (2.147), and the outer loop (2.149) places the poles
//! at −1 and −1 ± i (gains from the polynomial (s + 1)(s² + 2s + 2), computed at compile time).
//!
//!     cargo run --release --example companion

use mpc::SVector;
#[path = "common/mod.rs"]
mod common;

#[mpc::control_affine(
    state = [x1, x2, x3], input = [u],
    f = [x2, x3, -a0 * x1 - a1 * x2 - a2 * x3],
    g = [0.0, 0.0, 1.0],
    output = [x1],
    poles = [-1.0, (-1.0, 1.0)],
    expect_relative_degree = 3,
)]
pub struct Companion3 {
    pub a0: f64,
    pub a1: f64,
    pub a2: f64,
}

fn main() {
    let c = Companion3 {
        a0: 2.0,
        a1: 3.0,
        a2: 0.5,
    };
    println!(
        "companion (2.146), n = 3: relative degree {:?}, gains {:?}",
        Companion3::RELATIVE_DEGREE,
        Companion3::GAINS[0]
    );
    let y_ref = Companion3::constant_reference(&SVector::<f64, 1>::new(1.0));
    let mut x = SVector::<f64, 3>::zeros();
    let dt = 1e-3;
    println!("{:>6} {:>10} {:>11} {:>9}", "t", "y = x1", "error", "u");
    let mut log = common::plot::Log::default();
    for k in 0..=10000 {
        let t = k as f64 * dt;
        let u = c
            .control(&x, &y_ref)
            .expect("decoupling is 1: never singular");
        if k % 20 == 0 {
            log.push(t, &[x[0]], &[u[0]]);
        }
        if k % 500 == 0 {
            println!("{:6.2} {:10.6} {:11.3e} {:9.4}", t, x[0], x[0] - 1.0, u[0]);
        }
        let f = |x: &SVector<f64, 3>| c.dynamics(x, &u);
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (dt / 2.0)));
        let k3 = f(&(x + k2 * (dt / 2.0)));
        let k4 = f(&(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    log.write(
        "companion",
        "Companion form (2.146), n = 3, step to y = 1",
        (&["y = x1"], &[("y_ref", 1.0)]),
        (&["u"], &[]),
    );
}
