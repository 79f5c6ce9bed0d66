//! The two-link arm of the fixture: the expressions of the speed benchmark, their op counts with
//! and without CSE (SymPy's `cse` reaches 78 operations from 306).

use mpc_codegen::expr::{EmitOptions, ExprId, Graph};
use quote::{format_ident, quote};
use serde_json::Value;

const FIXTURE: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/fixtures/feedback_linearization.json"
));

/// L_f h, L_f² h and the decoupling row L_g L_f h for both outputs of the two-link arm.
fn two_link(g: &mut Graph) -> (Vec<ExprId>, Vec<String>) {
    let data: Value = serde_json::from_str(FIXTURE).unwrap();
    let s = data
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "TwoLinkArm")
        .unwrap();
    let strs = |v: &Value| -> Vec<String> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap().to_string())
            .collect()
    };
    let states = strs(&s["states"]);
    let f: Vec<ExprId> = strs(&s["f"])
        .iter()
        .map(|t| g.parse_math(t, None).unwrap())
        .collect();
    let cols: Vec<Vec<ExprId>> = s["g"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            strs(c)
                .iter()
                .map(|t| g.parse_math(t, None).unwrap())
                .collect()
        })
        .collect();
    let h: Vec<ExprId> = strs(&s["h"])
        .iter()
        .map(|t| g.parse_math(t, None).unwrap())
        .collect();
    let mut roots = Vec::new();
    for &hi in &h {
        let lf = g.lie_derivative(hi, &f, &states);
        let lf2 = g.lie_derivative(lf, &f, &states);
        roots.push(lf);
        roots.push(lf2);
        for c in &cols {
            roots.push(g.lie_derivative(lf, c, &states));
        }
    }
    (roots, states)
}

#[test]
fn cse_pays_on_the_two_link_arm() {
    let mut g = Graph::new();
    let (roots, _) = two_link(&mut g);
    let var = |n: &str| {
        let i = format_ident!("{}", n);
        quote!(#i)
    };
    let out = g.emit_rust(
        &roots,
        &EmitOptions {
            var: &var,
            temp_prefix: "__mpc_t",
        },
    );
    let tree = g.count_ops_many(&roots);
    println!(
        "two-link arm: {} ops without CSE, {} with CSE, {} lets",
        tree,
        out.ops,
        out.lets.len()
    );
    for l in &out.lets {
        println!("{l}");
    }
    for r in &out.roots {
        println!("=> {r}");
    }
    assert!(out.ops <= 78, "{} ops after CSE", out.ops);
}
