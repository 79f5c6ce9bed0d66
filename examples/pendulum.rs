//! The controlled pendulum (2.150) swung from hanging (θ = 0) to upright (θ = π) by the
//! feedback-linearising law (2.152) with the outer loop (2.145) — all of it generated at compile
//! time by `#[mpc::control_affine]` from the declaration below.
//!
//!     cargo run --release --example pendulum

use mpc::SVector;
#[path = "common/mod.rs"]
mod common;

/// ẋ1 = x2, ẋ2 = −(g/l) sin x1 + u/(m l²), y = x1 (2.150); the fields are the parameters.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [0.0, 0.0],
    poles = [-2.0, -3.0],
    expect_relative_degree = 2,
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

fn rk4(p: &Pendulum, x: &SVector<f64, 2>, u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 2> {
    let k1 = p.dynamics(x, u);
    let k2 = p.dynamics(&(x + k1 * (dt / 2.0)), u);
    let k3 = p.dynamics(&(x + k2 * (dt / 2.0)), u);
    let k4 = p.dynamics(&(x + k3 * dt), u);
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

fn main() {
    let p = Pendulum {
        m: 2.0,
        l: 0.5,
        g: 9.81,
    };
    println!("Pendulum (2.150), compiled by #[control_affine]:");
    println!(
        "  relative degree {:?}, zero dynamics {}, outer-loop gains k = {:?}",
        Pendulum::RELATIVE_DEGREE,
        Pendulum::ZERO_DYNAMICS,
        Pendulum::GAINS[0]
    );
    println!(
        "  law (2.152): u = m g l sin(x1) + m l² v;  outer loop (2.145): v = −6 (x1 − θ_ref) − 5 x2"
    );
    println!("  designed error dynamics: ë + 5ė + 6e = 0  (poles −2, −3)\n");

    let target = core::f64::consts::PI;
    let y_ref = Pendulum::constant_reference(&SVector::<f64, 1>::new(target));
    let mut x = SVector::<f64, 2>::new(0.0, 0.0);
    let dt = 1e-3; // control at 1 kHz, input held over each step (zero-order hold)
    let e0 = x[0] - target;
    println!(
        "{:>6} {:>10} {:>10} {:>12} {:>12} {:>9}",
        "t [s]", "θ [rad]", "θ_ref", "error", "designed", "u [N·m]"
    );
    let mut worst: f64 = 0.0;
    let mut log = common::plot::Log::default();
    for k in 0..=5000 {
        let t = k as f64 * dt;
        let u = match p.control(&x, &y_ref) {
            Ok(u) => u,
            Err(e) => {
                eprintln!("controller refused the state at t = {t}: {e}");
                return;
            }
        };
        let designed = e0 * (3.0 * (-2.0 * t).exp() - 2.0 * (-3.0 * t).exp());
        worst = worst.max((x[0] - target - designed).abs());
        if k % 10 == 0 {
            log.push(t, &[x[0], target + designed], &[u[0]]);
        }
        if k % 250 == 0 {
            println!(
                "{:6.2} {:10.6} {:10.6} {:12.3e} {:12.3e} {:9.4}",
                t,
                x[0],
                target,
                x[0] - target,
                designed,
                u[0]
            );
        }
        x = rk4(&p, &x, &u, dt);
    }
    println!(
        "\nupright after 5 s: θ = {:.6} rad (error {:.2e}); largest deviation from the designed error: {:.2e} rad (input held over each 1 ms step)",
        x[0],
        x[0] - target,
        worst
    );
    log.write(
        "pendulum",
        "Pendulum (2.150) swung up by feedback linearisation (2.152)",
        (
            &["θ [rad]", "designed θ_ref + e(t) [rad]"],
            &[("θ_ref = π", core::f64::consts::PI)],
        ),
        (&["u [N·m]"], &[]),
    );
    let nan = SVector::<f64, 2>::new(f64::NAN, 0.0);
    println!(
        "a NaN state is refused, not propagated: {:?}",
        p.control(&nan, &y_ref)
    );
}
