//! Lie derivatives of the five systems of `tests/fixtures/feedback_linearization.json` against
//! the SymPy reference values at its sample points (1e-9 relative).

use mpc_codegen::expr::{ExprId, Graph};
use serde_json::Value;

const FIXTURE: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/fixtures/feedback_linearization.json"
));

fn strs(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// One system: states, parameters, and f, g (columns), h parsed from the SymPy strings.
struct System {
    name: String,
    states: Vec<String>,
    params: Vec<(String, f64)>,
    f: Vec<ExprId>,
    g: Vec<Vec<ExprId>>,
    h: Vec<ExprId>,
}

fn load(gr: &mut Graph, s: &Value) -> System {
    let states = strs(&s["states"]);
    let params: Vec<(String, f64)> = s["params"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
        .collect();
    let known: Vec<String> = states
        .iter()
        .cloned()
        .chain(params.iter().map(|p| p.0.clone()))
        .collect();
    let mut parse = |t: &str| gr.parse_math(t, Some(&known)).unwrap();
    let f = strs(&s["f"]).iter().map(|t| parse(t)).collect();
    let g = s["g"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| strs(c).iter().map(|t| parse(t)).collect())
        .collect();
    let h = strs(&s["h"]).iter().map(|t| parse(t)).collect();
    System {
        name: s["name"].as_str().unwrap().into(),
        states,
        params,
        f,
        g,
        h,
    }
}

#[test]
fn lie_derivatives_match_sympy() {
    let data: Value = serde_json::from_str(FIXTURE).unwrap();
    let systems = data.as_array().unwrap();
    assert_eq!(systems.len(), 5);
    let mut checked = 0;
    for s in systems {
        let mut gr = Graph::new();
        let sys = load(&mut gr, s);
        let points = s["points"].as_array().unwrap();
        for (o, out) in s["outputs"].as_array().unwrap().iter().enumerate() {
            let r = out["relative_degree"].as_u64().unwrap() as usize;
            // L_f^k h for k = 0..=r, and the decoupling row L_gj L_f^{r-1} h.
            let mut lie = vec![sys.h[o]];
            for k in 0..r {
                let next = gr.lie_derivative(lie[k], &sys.f, &sys.states);
                lie.push(next);
            }
            let row: Vec<ExprId> = sys
                .g
                .iter()
                .map(|gj| gr.lie_derivative(lie[r - 1], gj, &sys.states))
                .collect();
            // Below the relative degree the input does not appear: L_g L_f^k h ≡ 0 for k < r-1.
            for (k, &lk) in lie.iter().enumerate().take(r - 1) {
                for gj in &sys.g {
                    let z = gr.lie_derivative(lk, gj, &sys.states);
                    assert!(
                        gr.is_zero(z),
                        "{}: L_g L_f^{k} h = {}",
                        sys.name,
                        gr.to_math(z)
                    );
                }
            }
            for (p, pt) in points.iter().enumerate() {
                let pt: Vec<f64> = pt
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let env = |n: &str| {
                    sys.states
                        .iter()
                        .position(|s| s == n)
                        .map(|i| pt[i])
                        .or_else(|| sys.params.iter().find(|q| q.0 == n).map(|q| q.1))
                };
                let want_lf = out["lie_f_values"][p].as_array().unwrap();
                for k in 0..r {
                    let got = gr.eval(lie[k], &env).unwrap();
                    let want = want_lf[k].as_f64().unwrap();
                    assert!(
                        close(got, want),
                        "{} L_f^{k} h at {p}: {got} vs {want}",
                        sys.name
                    );
                }
                let got = gr.eval(lie[r], &env).unwrap();
                let want = out["lie_f_r_values"][p].as_f64().unwrap();
                assert!(
                    close(got, want),
                    "{} L_f^r h at {p}: {got} vs {want}",
                    sys.name
                );
                for (j, &e) in row.iter().enumerate() {
                    let got = gr.eval(e, &env).unwrap();
                    let want = out["decoupling_row_values"][p][j].as_f64().unwrap();
                    assert!(
                        close(got, want),
                        "{} L_g{j} L_f^(r-1) h at {p}: {got} vs {want}",
                        sys.name
                    );
                }
                checked += 1;
            }
        }
    }
    // 5 points × (1 + 1 + 1 + 1 + 2) outputs.
    assert_eq!(checked, 30);
}

#[test]
fn symbolic_forms_agree_with_sympy_expressions() {
    // The fixture also gives SymPy's expressions: ours minus theirs is identically zero.
    let data: Value = serde_json::from_str(FIXTURE).unwrap();
    for s in data.as_array().unwrap() {
        let mut gr = Graph::new();
        let sys = load(&mut gr, s);
        let known: Vec<String> = sys
            .states
            .iter()
            .cloned()
            .chain(sys.params.iter().map(|p| p.0.clone()))
            .collect();
        for (o, out) in s["outputs"].as_array().unwrap().iter().enumerate() {
            let r = out["relative_degree"].as_u64().unwrap() as usize;
            let mut l = sys.h[o];
            for k in 0..r {
                let theirs = gr
                    .parse_math(out["lie_f_expr"][k].as_str().unwrap(), Some(&known))
                    .unwrap();
                let d = gr.sub(l, theirs);
                assert!(
                    gr.is_zero(d),
                    "{}: L_f^{k} h differs by {}",
                    sys.name,
                    gr.to_math(d)
                );
                l = gr.lie_derivative(l, &sys.f, &sys.states);
            }
            let theirs = gr
                .parse_math(out["lie_f_r_expr"].as_str().unwrap(), Some(&known))
                .unwrap();
            let d = gr.sub(l, theirs);
            assert!(
                gr.is_zero(d),
                "{}: L_f^r h differs by {}",
                sys.name,
                gr.to_math(d)
            );
        }
    }
}
