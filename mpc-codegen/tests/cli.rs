//! The `mpc-codegen` binary end to end: `expand` prints exactly what the macros emit, `report`
//! prints the derivation in three formats, and errors in the file come out as the compiler's,
//! `FILE:LINE:COL: error: …`, with exit status 1.

use proc_macro2::TokenStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mpc-codegen"))
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(name)
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A source file in the target directory (tests must not write next to the sources).
fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The attribute arguments and the struct of the first `#[mpc::<mac>]` struct of a file.
fn declaration(src: &str, mac: &str) -> (TokenStream, TokenStream) {
    let file = syn::parse_file(src).unwrap();
    for item in file.items {
        if let syn::Item::Struct(mut s) = item
            && let Some(i) = s.attrs.iter().position(|a| {
                a.path().segments.last().map(|x| x.ident.to_string()) == Some(mac.into())
            })
        {
            let attr = s.attrs.remove(i);
            let args = match attr.meta {
                syn::Meta::List(l) => l.tokens,
                _ => TokenStream::new(),
            };
            return (args, quote::ToTokens::into_token_stream(s));
        }
    }
    panic!("no #[{mac}] struct");
}

fn pretty(ts: TokenStream) -> String {
    prettyplease::unparse(&syn::parse2::<syn::File>(ts).expect("emitted code parses"))
}

#[test]
fn expand_prints_what_the_compiler_builds() {
    let path = example("pendulum.rs");
    let o = run(&["expand", "--full", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.starts_with("// ---- #[control_affine] Pendulum ----\n"),
        "{out}"
    );
    // The same tokens as the proc-macro's own function, pretty-printed.
    let src = std::fs::read_to_string(&path).unwrap();
    let (args, item) = declaration(&src, "control_affine");
    let direct = pretty(mpc_codegen::expand::control_affine(args, item));
    assert!(
        out.contains(&direct),
        "CLI output differs from the macro's:\n{out}"
    );
    for want in [
        "pub const RELATIVE_DEGREE: [usize; 1] = [2];",
        "pub fn linearizing_control<",
        "Normal form (2.171): `z = (x1, x2)`",
    ] {
        assert!(out.contains(want), "missing `{want}`");
    }
    assert!(!out.contains("compile_error"));
}

#[test]
fn expand_linear_mpc_is_the_macros_output() {
    let path = example("double_integrator_mpc.rs");
    let o = run(&["expand", "--full", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let src = std::fs::read_to_string(&path).unwrap();
    let (args, item) = declaration(&src, "linear_mpc");
    let direct = pretty(mpc_codegen::expand::linear_mpc(args, item));
    assert!(stdout(&o).contains(&direct), "{}", stdout(&o));
    assert!(stdout(&o).contains("pub const H: ["));
    assert!(!stdout(&o).contains("--full prints them"));
}

#[test]
fn expand_elides_long_tables_unless_full() {
    // Issue 12: the double integrator's expansion under 1,500 lines with `--full` off.
    let path = example("double_integrator_mpc.rs");
    let (short, full) = (
        stdout(&run(&["expand", path.to_str().unwrap()])),
        stdout(&run(&["expand", "--full", path.to_str().unwrap()])),
    );
    let (ls, lf) = (short.lines().count(), full.lines().count());
    println!("double_integrator_mpc expansion: {ls} lines, {lf} with --full");
    assert!(ls < 1500, "{ls} lines");
    assert!(lf > 3 * ls, "{lf} vs {ls}");
    // A 50×2 table is elided, a short one is not.
    assert!(
        short.contains("pub const F_X: [f64; 100] = [/* 100 numbers (--full prints them) */];")
    );
    assert!(short.contains("pub const NX: usize = 2;"));
    assert!(
        short.contains("pub const A: [f64; 4] = [1f64, 0.1f64, 0f64, 1f64];"),
        "{short}"
    );
}

#[test]
fn report_formats() {
    let path = example("predator_prey.rs");
    let p = path.to_str().unwrap();
    let md = stdout(&run(&["report", p]));
    assert!(md.contains("    ÿ = 2*x1*(x1^2 + x2) + x1 + u\n"), "{md}");
    assert!(md.contains("    u = -2*x1*(x1^2 + x2) - x1 + v\n"), "{md}");
    let tex = stdout(&run(&["report", p, "--format", "latex"]));
    assert!(tex.contains("\\ddot{y} &= "), "{tex}");
    assert!(tex.contains("\\subsection*{PredatorPrey}"), "{tex}");
    let json = stdout(&run(&["report", p, "--format", "json"]));
    let v: serde_json::Value = serde_json::from_str(&json).expect("JSON");
    let out = &v["items"][0]["outputs"][0];
    assert_eq!(out["relative_degree"], 2);
    assert_eq!(out["lie_derivatives"][1], "x1^2 + x2");
    assert_eq!(out["decoupling_row"][0], "1");
}

#[test]
fn report_of_a_stacked_mpc_has_both_parts() {
    let path = example("pendulum_mpc.rs");
    let o = run(&["report", path.to_str().unwrap(), "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let it = &v["items"][0];
    assert_eq!(it["outputs"][0]["relative_degree"], 2);
    let mpc = &it["mpc"];
    let n = mpc["A"].as_array().unwrap().len();
    let nh = mpc["horizon"].as_u64().unwrap() as usize;
    assert_eq!(mpc["H"].as_array().unwrap().len(), nh);
    assert_eq!(mpc["F_x"][0].as_array().unwrap().len(), n);
    assert!(mpc["cond_H"].as_f64().unwrap() >= 1.0);
    assert!(mpc["A_c"].is_array() && mpc["x_op"].is_array(), "{mpc}");
    assert!(mpc["source"].as_str().unwrap().contains("Jacobians"));
}

#[test]
fn declaration_errors_have_line_column_and_status_1() {
    let src = "\n#[mpc::control_affine(\n    state = [x1, x2], input = [u],\n    f = [x2, y],\n    g = [0.0, 1.0],\n    output = [x1],\n)]\npub struct Bad;\n";
    let p = temp_file("bad_model.rs", src);
    for cmd in ["expand", "report"] {
        let o = run(&[cmd, p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{cmd}");
        let err = stderr(&o);
        // `y` is on line 4, column 14.
        assert!(
            err.starts_with(&format!("{}:4:14: error: ", p.display())),
            "{cmd}: {err}"
        );
        assert!(err.contains("`y`"), "{err}");
        assert!(stdout(&o).is_empty());
    }
}

#[test]
fn errors_of_a_stacked_linear_mpc_are_reported_too() {
    let src = "#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, 0.0], g = [0.0, 1.0], output = [x1])]\n#[mpc::linear_mpc(q = diag(1.0, 1.0), r = [[1.0]], horizon = 0, sample_time = 0.1)]\npub struct Di;\n";
    let p = temp_file("bad_stacked.rs", src);
    for cmd in ["expand", "report"] {
        let o = run(&[cmd, p.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {}", stdout(&o));
        let err = stderr(&o);
        assert!(err.contains(":2:"), "{cmd}: error on line 2: {err}");
        assert!(err.contains("horizon"), "{err}");
    }
}

#[test]
fn syntax_errors_and_bad_usage() {
    let p = temp_file("syntax.rs", "struct {\n");
    let o = run(&["report", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(":1:"), "{}", stderr(&o));
    let o = run(&["report", p.to_str().unwrap(), "--format", "pdf"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("accepted are md, latex, json"));
    let o = run(&["frobnicate", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let o = run(&["report", "/nonexistent/file.rs"]);
    assert_eq!(o.status.code(), Some(1));
    let o = run(&[
        "report",
        example("predator_prey.rs").to_str().unwrap(),
        "--item",
        "Nope",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("annotated are: PredatorPrey"),
        "{}",
        stderr(&o)
    );
}
