//! The PyO3 bindings of python/ (README "Python"): `python/run_test.sh` builds the module (its own
//! workspace, release profile, PyO3 with the stable ABI) and runs python/test_mpc.py, which drives
//! the double-integrator MPC and the pendulum law from Python and checks that the Python-driven
//! loop gives, bit for bit, the inputs of the same loop run in Rust. Needs `python3` on PATH
//! (CPython ≥ 3.8), as the README's set-up says.

use std::process::Command;

#[test]
fn python_bindings_drive_the_controllers() {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/python/run_test.sh");
    let out = Command::new("sh")
        .arg(script)
        .output()
        .expect("sh runs python/run_test.sh");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "python/run_test.sh failed:\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("python double_integrator steps=120")
            && stdout.contains("identical_to_rust=yes"),
        "{stdout}"
    );
    assert!(stdout.contains("python pendulum t=5s"), "{stdout}");
}
