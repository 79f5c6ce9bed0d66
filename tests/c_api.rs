//! The C firmware flow of README "C firmware": `cargo build` of a crate whose declarations
//! carry `c_api` gives a static library, `mpc-codegen header` its header; a C program
//! (tests/c_api/main.c) compiled with the `cc` crate's compiler and linked against them runs a
//! closed loop through the C API, and every number it prints equals, bit for bit, the same
//! loop run here through the Rust API of the same declarations.

use std::path::{Path, PathBuf};
use std::process::Command;

#[allow(dead_code)]
#[path = "c_api/src/decl.rs"]
mod decl;

use decl::{DoubleIntegrator, DoubleIntegratorMpc, MeasuredMpc, Pendulum};
use mpc::__private::capi as code;
use mpc::{SMatrix, SVector};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/c_api");

/// The target directory this test runs from (target/debug/deps/c_api-… → target).
fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.ancestors().nth(3).expect("target dir").to_path_buf()
}

fn host_triple() -> String {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc).arg("-vV").output().expect("rustc runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("rustc -vV names the host")
        .to_string()
}

/// Builds the static library in this test's own target directory (the dependencies are
/// shared with the test build) and returns its path and the native libraries it needs.
fn build_staticlib(target: &Path) -> (PathBuf, Vec<String>) {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "rustc",
            "--quiet",
            "-p",
            "mpc-capi-check",
            "--message-format=json",
        ])
        .arg("--manifest-path")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .arg("--target-dir")
        .arg(target)
        .args(["--", "--print", "native-static-libs"])
        .output()
        .expect("cargo runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "staticlib build failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // rustc's note (replayed by cargo when the crate is fresh): "native-static-libs: -lc …".
    let libs = stdout
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["message"]["message"].as_str().map(str::to_string))
        .find_map(|m| m.strip_prefix("native-static-libs: ").map(str::to_string))
        .expect("rustc reports the native libraries of the static library");
    let lib = target.join("debug").join("libmpc_capi_check.a");
    assert!(lib.exists(), "{} missing", lib.display());
    (lib, libs.split_whitespace().map(str::to_string).collect())
}

fn run_c(out_dir: &Path, lib: &Path, native: &[String]) -> String {
    let src = std::fs::read_to_string(format!("{DIR}/src/decl.rs")).unwrap();
    let header = mpc_codegen::header::header_source(
        &src,
        mpc_codegen::expand::MACROS,
        None,
        "MPC_CAPI_CHECK_H",
    )
    .unwrap_or_else(|e| panic!("header: {e:?}"));
    std::fs::write(out_dir.join("mpc_capi_check.h"), &header).unwrap();
    let host = host_triple();
    let compiler = cc::Build::new()
        .target(&host)
        .host(&host)
        .opt_level(2)
        .out_dir(out_dir)
        .cargo_metadata(false)
        .get_compiler();
    let exe = out_dir.join("main");
    let mut cmd = compiler.to_command();
    cmd.arg("-std=c11")
        .arg("-Wall")
        .arg("-Werror")
        // IEEE arithmetic as in Rust: no fused multiply-add contraction.
        .arg("-ffp-contract=off")
        .arg(format!("{DIR}/main.c"))
        .arg("-I")
        .arg(out_dir)
        .arg("-o")
        .arg(&exe)
        .arg(lib)
        .args(native)
        .arg("-lm");
    let out = cmd.output().expect("C compiler runs");
    assert!(
        out.status.success(),
        "C build failed:\n{}\nheader:\n{header}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&exe).output().expect("C program runs");
    assert!(run.status.success(), "C program failed: {run:?}");
    String::from_utf8(run.stdout).unwrap()
}

fn bits(v: f64) -> String {
    format!("{:016x}", v.to_bits())
}

/// What main.c prints, computed through the Rust API.
fn expected() -> String {
    let mut s = String::new();
    let size = std::mem::size_of::<DoubleIntegratorMpc>();
    assert_eq!(decl::di_size(), size);
    for c in [
        code::TOO_SMALL,
        code::NULL_POINTER,
        code::MISALIGNED,
        code::OK,
    ] {
        let what = match c {
            code::TOO_SMALL => "init_small",
            code::NULL_POINTER => "init_null",
            code::MISALIGNED => "init_misaligned",
            _ => "init",
        };
        s += &format!("di {what} {c}\n");
    }
    let mut ctrl = DoubleIntegratorMpc::new();
    let mut x = [5.0f64, 0.0];
    let (a, b) = (DoubleIntegrator::A, DoubleIntegrator::B);
    let mut derated = 0;
    for k in 0..60 {
        if k == 30 {
            let bad = ctrl.set_input_bounds(&[0.5], &[0.4]).unwrap_err();
            s += &format!("di set_bad {}\n", code::error_code(&bad));
            s += &format!("di set_null {}\n", code::NULL_POINTER);
            ctrl.set_input_bounds(&[-0.3], &[0.25])
                .expect("valid bounds");
            s += &format!("di set {}\n", code::OK);
        }
        let st = ctrl.step(&x).expect("finite state");
        let status = code::status_code(st.status);
        let u = st.u[0];
        derated += (k >= 30 && (u == 0.25 || u == -0.3)) as usize;
        s += &format!(
            "di {k} {status} {} {} {}\n",
            bits(u),
            bits(x[0]),
            bits(x[1])
        );
        let x0 = a[0] * x[0] + a[1] * x[1] + b[0] * u;
        let x1 = a[2] * x[0] + a[3] * x[1] + b[1] * u;
        x = [x0, x1];
    }
    assert!(
        derated > 3,
        "the run-time input bound never bound ({derated})"
    );
    let e = ctrl.step(&[f64::NAN, 0.0]).unwrap_err();
    s += &format!("di nan {}\n", code::error_code(&e));
    s += &format!("di null {}\n", code::NULL_POINTER);
    s += &format!("di reset {}\n", code::OK);

    s += &format!("kf init {}\n", code::OK);
    let mut kf = MeasuredMpc::new();
    let mut x = [0.0f64, 0.0];
    for k in 0..150 {
        let st = kf.step_output(&[x[0]]).expect("finite output");
        let status = code::status_code(st.status);
        let u = st.u[0];
        s += &format!(
            "kf {k} {status} {} {} {}\n",
            bits(u),
            bits(x[0]),
            bits(x[1])
        );
        let ud = u + 0.3;
        x = [x[0] + 0.1 * x[1] + 0.005 * ud, x[1] + 0.1 * ud];
    }
    println!(
        "kf: position after 150 steps {} (reference 0.5, disturbance 0.3)",
        x[0]
    );
    assert!(
        (x[0] - 0.5).abs() < 1e-6,
        "output feedback tracks: {}",
        x[0]
    );
    let e = kf.step_output(&[f64::NAN]).unwrap_err();
    s += &format!("kf nan {}\n", code::error_code(&e));
    s += &format!("kf null {}\n", code::NULL_POINTER);

    let p = Pendulum {
        m: 2.0,
        l: 0.5,
        g: 9.81,
    };
    let mut x = SVector::<f64, 2>::new(0.3, 0.0);
    let y_ref = SMatrix::<f64, 1, 3>::new(0.1, 0.0, 0.0);
    let dt = 0.01;
    for k in 0..200 {
        let u = p.control(&x, &y_ref).expect("law defined")[0];
        s += &format!("pendulum {k} 0 {} {} {}\n", bits(u), bits(x[0]), bits(x[1]));
        let x0 = x[0] + dt * x[1];
        let x1 = x[1] + dt * (-(p.g / p.l) * x[0].sin() + u / (p.m * p.l * p.l));
        x = SVector::<f64, 2>::new(x0, x1);
    }
    let u = p
        .linearizing_control(&x, &SVector::<f64, 1>::new(0.5))
        .expect("law defined")[0];
    s += &format!("pendulum lin 0 {}\n", bits(u));
    s += &format!("pendulum inf_param {}\n", code::NON_FINITE_PARAMETER);
    s += &format!("pendulum null {}\n", code::NULL_POINTER);
    s
}

#[test]
fn c_program_matches_rust_bit_for_bit() {
    let target = target_dir();
    let (lib, native) = build_staticlib(&target);
    let out_dir = target.join("c_api_test");
    std::fs::create_dir_all(&out_dir).unwrap();
    let c = run_c(&out_dir, &lib, &native);
    let want = expected();
    // Line by line, so a difference names the step.
    for (i, (got, want)) in c.lines().zip(want.lines()).enumerate() {
        assert_eq!(got, want, "line {} differs", i + 1);
    }
    assert_eq!(c.lines().count(), want.lines().count(), "C output:\n{c}");
    // The loop did something: the MPC saturates, then settles; the law tracks y_ref = 0.1.
    assert!(
        c.contains("di 0 0 bff0000000000000"),
        "u(0) = −1 (saturated)"
    );
}
