//! The JSON contract of `mpc-codegen report` (issue 5) checked against the independent SymPy
//! reference `tests/fixtures/feedback_linearization.json`, without Python: for each of the five
//! fixture systems declared in `tests/feedback_models.rs`, the report's expression strings are
//! parsed back (`Graph::parse_math`) and evaluated at the reference's sample points, with the
//! reference's parameter values: L_f^k h (k < r), L_f^r h, the decoupling row, det A(x), and the
//! law u = A(x)⁻¹(v − b(x)) at v = 0.5.

use mpc_codegen::emit::report::Format;
use mpc_codegen::expand::MACROS;
use mpc_codegen::expr::Graph;
use mpc_codegen::inspect::report_source;
use serde_json::Value;

const MODELS: &str = include_str!("feedback_models.rs");
const REFERENCE: &str = include_str!("fixtures/feedback_linearization.json");

fn report(name: &str) -> Value {
    let json = report_source(MODELS, MACROS, Format::Json, Some(name))
        .unwrap_or_else(|e| panic!("report of {name}: {e:?}"));
    let v: Value = serde_json::from_str(&json).expect("the report is JSON");
    v["items"][0].clone()
}

fn reference(name: &str) -> Value {
    let all: Value = serde_json::from_str(REFERENCE).unwrap();
    all.as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == name)
        .unwrap_or_else(|| panic!("{name} not in the fixture"))
        .clone()
}

/// Evaluates a report expression with the reference's parameters, the state at a sample point
/// and the given virtual inputs.
fn eval(expr: &str, reference: &Value, point: &[f64], virt: &[(String, f64)]) -> f64 {
    let mut env: Vec<(String, f64)> = reference["params"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
        .collect();
    for (s, x) in reference["states"].as_array().unwrap().iter().zip(point) {
        env.push((s.as_str().unwrap().to_string(), *x));
    }
    env.extend(virt.iter().cloned());
    let mut g = Graph::new();
    let e = g
        .parse_math(expr, None)
        .unwrap_or_else(|e| panic!("`{expr}` does not parse: {e:?}"));
    let lookup = |n: &str| env.iter().find(|(k, _)| k == n).map(|(_, v)| *v);
    g.eval(e, &lookup)
        .unwrap_or_else(|e| panic!("`{expr}` does not evaluate: {e:?}"))
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-8 * b.abs().max(1.0),
        "{what}: report gives {a}, SymPy {b}"
    );
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Compares the report of `item` (a struct of tests/feedback_models.rs) with the fixture's
/// `system`; returns the number of (output, point) pairs checked.
fn check(item: &str, system: &str) -> usize {
    let rep = report(item);
    let r = reference(system);
    assert_eq!(rep["name"], item);
    assert_eq!(rep["states"], r["states"], "{item}: states");
    assert_eq!(
        rep["inputs"].as_array().unwrap().len() as u64,
        r["inputs"].as_u64().unwrap()
    );
    let points: Vec<Vec<f64>> = r["points"].as_array().unwrap().iter().map(floats).collect();
    let outs = rep["outputs"].as_array().unwrap();
    let routs = r["outputs"].as_array().unwrap();
    assert_eq!(outs.len(), routs.len(), "{item}: number of outputs");
    let mut checked = 0;
    for (k, (o, ro)) in outs.iter().zip(routs).enumerate() {
        assert_eq!(
            o["relative_degree"], ro["relative_degree"],
            "{item} y{k}: relative degree"
        );
        let lie = o["lie_derivatives"].as_array().unwrap();
        assert_eq!(lie.len() as u64, ro["relative_degree"].as_u64().unwrap());
        for (p, pt) in points.iter().enumerate() {
            let want = floats(&ro["lie_f_values"][p]);
            for (j, e) in lie.iter().enumerate() {
                let got = eval(e.as_str().unwrap(), &r, pt, &[]);
                close(got, want[j], &format!("{item} y{k} L_f^{j} h at point {p}"));
            }
            let got = eval(o["lie_f_r"].as_str().unwrap(), &r, pt, &[]);
            close(
                got,
                ro["lie_f_r_values"][p].as_f64().unwrap(),
                &format!("{item} y{k} L_f^r h at point {p}"),
            );
            let want = floats(&ro["decoupling_row_values"][p]);
            let row = o["decoupling_row"].as_array().unwrap();
            assert_eq!(row.len(), want.len());
            for (j, e) in row.iter().enumerate() {
                let got = eval(e.as_str().unwrap(), &r, pt, &[]);
                close(
                    got,
                    want[j],
                    &format!("{item} y{k} decoupling[{j}] at point {p}"),
                );
            }
            checked += 1;
        }
    }
    // The law at v = 0.5 (every virtual input), against the reference's u.
    let virt: Vec<(String, f64)> = rep["virtual_inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| (v.as_str().unwrap().to_string(), 0.5))
        .collect();
    let law = rep["control_law"].as_array().unwrap();
    assert_eq!(
        law.len() as u64,
        r["inputs"].as_u64().unwrap(),
        "{item}: law"
    );
    for (p, pt) in points.iter().enumerate() {
        let want = floats(&r["u_at_v_half"][p]);
        for (j, e) in law.iter().enumerate() {
            let got = eval(e.as_str().unwrap(), &r, pt, &virt);
            close(got, want[j], &format!("{item} u{j} at v = 0.5, point {p}"));
        }
        if let Some(det) = rep.get("decoupling_det") {
            // det A is compared through the reference's expression, evaluated by our parser too
            // (SymPy's `**` is accepted).
            let want = eval(r["decoupling_det_expr"].as_str().unwrap(), &r, pt, &[]);
            close(
                eval(det.as_str().unwrap(), &r, pt, &[]),
                want,
                &format!("{item} det A at point {p}"),
            );
        }
    }
    checked
}

#[test]
fn predator_prey_matches_sympy() {
    assert_eq!(check("PredatorPrey", "PredatorPrey"), 5);
}

#[test]
fn pendulum_matches_sympy() {
    assert_eq!(check("Pendulum", "Pendulum"), 5);
}

#[test]
fn companion3_matches_sympy() {
    assert_eq!(check("Companion3", "Companion3"), 5);
}

#[test]
fn ball_beam_matches_sympy() {
    assert_eq!(check("BallBeam", "BallBeam"), 5);
}

#[test]
fn two_link_arm_matches_sympy_in_both_forms() {
    assert_eq!(check("TwoLinkArm", "TwoLinkArm"), 10);
    // The mechanical declaration: its f, g come from M, C, g (2.156), its law is (2.158).
    assert_eq!(check("TwoLinkArmMechanical", "TwoLinkArm"), 10);
}

#[test]
fn predator_prey_markdown_is_the_seeds_derivation() {
    let md = report_source(MODELS, MACROS, Format::Markdown, Some("PredatorPrey")).unwrap();
    for line in [
        "    y = x1\n",
        "    ẏ = x1^2 + x2\n",
        "    ÿ = 2*x1*(x1^2 + x2) + x1 + u\n",
        "z = (y, ẏ)",
        "    u = -2*x1*(x1^2 + x2) - x1 + v\n",
        "relative degree of y: 2",
        "zero dynamics: dimension 0",
        "decoupling matrix A(x) = [[1]]",
        "linearisable: yes",
    ] {
        assert!(md.contains(line), "missing `{line}` in\n{md}");
    }
}
