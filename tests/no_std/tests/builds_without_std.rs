//! The `#![no_std]` crate builds on its own, i.e. with `mpc` compiled without `std`, and its
//! generated controllers compute.

use std::process::Command;

#[test]
fn generated_controllers_compute_in_no_std_crate() {
    let u = mpc_nostd_check::pendulum_torque(0.3, 0.0).expect("law defined");
    // (2.153): u = m g l sin(x1) + m l² (−p0 x1 − p1 x2) with poles −2, −3: p0 = 6, p1 = 5.
    let expected = 2.0 * 9.81 * 0.5 * 0.3f32.sin() + 2.0 * 0.25 * (-6.0 * 0.3);
    assert!((u - expected).abs() < 1e-4, "{u} vs {expected}");
    let ut = mpc_nostd_check::taylor_pendulum_torque(0.3, 0.0).expect("law defined");
    assert!(
        (ut - expected).abs() < 1e-4,
        "Taylor mode: {ut} vs {expected}"
    );
    let u = mpc_nostd_check::mpc_input([5.0, 0.0]).expect("solved");
    assert!((u + 1.0).abs() < 1e-9, "saturates at the lower bound: {u}");
    // From hanging towards upright the normal-form MPC saturates at its upper limit exactly.
    let u = mpc_nostd_check::nf_mpc_torque(0.0, 0.0).expect("finite state");
    assert_eq!(u, 2.5, "saturates at the upper limit: {u}");
    assert_eq!(mpc_nostd_check::nf_mpc_torque(f32::NAN, 0.0), None);
    // Output feedback through the Kalman filter reaches the reference despite the disturbance.
    let y = mpc_nostd_check::output_feedback(600, 0.3).expect("no fault");
    assert!((y - 0.5).abs() < 1e-3, "final position {y}");
    // The nonlinear MPC (real-time iterations, f32) brings the pendulum back from 0.5 rad
    // within its torque limit; a non-finite state is a fault, not a NaN input.
    let mut c = mpc_nostd_check::RtiPendulumNmpc::<f32>::new(mpc_nostd_check::RtiPendulum);
    let (mut th, mut om) = (0.5f32, 0.0f32);
    for k in 0..200 {
        let u = mpc_nostd_check::nmpc_torque(&mut c, th, om).expect("finite state");
        assert!(u.abs() <= 5.0 + 1e-4, "step {k}: u = {u}");
        if k == 0 {
            assert!(u < 0.0, "pushes back: {u}");
        }
        for _ in 0..10 {
            let h = 0.005;
            (th, om) = (th + h * om, om + h * (-9.81 * th.sin() + u));
        }
    }
    assert!(
        th.abs() < 1e-2 && om.abs() < 1e-2,
        "regulated: ({th}, {om})"
    );
    assert_eq!(mpc_nostd_check::nmpc_torque(&mut c, f32::NAN, 0.0), None);
    // Integral action (f32): a plant 20 % heavier than declared still reaches 0.5 rad.
    let y = mpc_nostd_check::integral_pendulum(20_000, 2.4).expect("no fault");
    assert!((y - 0.5).abs() < 1e-4, "final angle {y}");
}

#[test]
fn builds_alone_without_the_std_feature() {
    // Building only this package leaves `mpc`'s default features off (no workspace feature
    // unification), so nalgebra, num-traits and mpc-runtime are compiled for `no_std`. A
    // separate target directory avoids waiting on the lock of the running `cargo test`.
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
    let target = concat!(env!("CARGO_MANIFEST_DIR"), "/../../target/no_std_check");
    let out = Command::new(cargo)
        .args([
            "build",
            "--quiet",
            "--manifest-path",
            manifest,
            "--target-dir",
            target,
        ])
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "no_std build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
