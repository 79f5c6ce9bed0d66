//! The predator–prey dynamics (2.162) linearised through the output y = x1 (2.165): the
//! compiler finds ẏ = x1² + x2, ÿ = x1(2x1² + 2x2 + 1) + u, the normal form z = (y, ẏ) (2.171)
//! and the law (2.173), and here y tracks a sinusoid.
//!
//!     cargo run --release --example predator_prey

use mpc::{SMatrix, SVector};
#[path = "common/mod.rs"]
mod common;

#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x1.powi(2) + x2, x1],
    g = [0.0, 1.0],
    output = [x1],
    poles = [-1.0, -2.0],
)]
pub struct PredatorPrey;

fn main() {
    let m = PredatorPrey;
    println!(
        "predator–prey (2.162), y = x1: relative degree {:?}, gains {:?}",
        PredatorPrey::RELATIVE_DEGREE,
        PredatorPrey::GAINS[0]
    );
    let reference =
        |t: f64| SMatrix::<f64, 1, 3>::new(0.5 * t.sin(), 0.5 * t.cos(), -0.5 * t.sin());
    let mut x = SVector::<f64, 2>::new(0.4, -0.3);
    let dt = 1e-3;
    println!(
        "{:>6} {:>10} {:>10} {:>11} {:>9}",
        "t", "y = x1", "y_ref", "error", "u"
    );
    let mut log = common::plot::Log::default();
    for k in 0..=8000 {
        let t = k as f64 * dt;
        let u = m
            .control(&x, &reference(t))
            .expect("decoupling is 1: never singular");
        if k % 20 == 0 {
            log.push(t, &[x[0], reference(t)[0]], &[u[0]]);
        }
        if k % 500 == 0 {
            println!(
                "{:6.2} {:10.6} {:10.6} {:11.3e} {:9.4}",
                t,
                x[0],
                reference(t)[0],
                x[0] - reference(t)[0],
                u[0]
            );
        }
        let f = |x: &SVector<f64, 2>| m.dynamics(x, &u);
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (dt / 2.0)));
        let k3 = f(&(x + k2 * (dt / 2.0)));
        let k4 = f(&(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    log.write(
        "predator_prey",
        "Predator–prey (2.162), y = x1 tracking a sinusoid",
        (&["y = x1", "y_ref"], &[]),
        (&["u"], &[]),
    );
}
