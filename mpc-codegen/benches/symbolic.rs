//! The symbolic engine on the two-link arm of `tests/fixtures/feedback_linearization.json`
//! (its `f` and `g` with M(q)⁻¹ written out): L_f h, L_f² h and the decoupling row L_g L_f h for
//! both outputs, simplified, plus CSE emission. For scale, SymPy 1.14 needs 83 ms for the same
//! differentiation and its `cse`.
//!
//! `cargo bench -p mpc-codegen --bench symbolic -- --warm-up-time 1 --measurement-time 3`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use mpc_codegen::expr::{EmitOptions, ExprId, Graph};
use quote::{format_ident, quote};
use serde_json::Value;
use std::hint::black_box;

const FIXTURE: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/fixtures/feedback_linearization.json"
));

struct Arm {
    states: Vec<String>,
    f: Vec<String>,
    g: Vec<Vec<String>>,
    h: Vec<String>,
}

fn arm() -> Arm {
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
    Arm {
        states: strs(&s["states"]),
        f: strs(&s["f"]),
        g: s["g"].as_array().unwrap().iter().map(strs).collect(),
        h: strs(&s["h"]),
    }
}

/// The parsed model: f, the columns of g, h.
type Parsed = (Vec<ExprId>, Vec<Vec<ExprId>>, Vec<ExprId>);

fn parse(gr: &mut Graph, a: &Arm) -> Parsed {
    let mut p = |t: &String| gr.parse_math(t, None).unwrap();
    let f = a.f.iter().map(&mut p).collect();
    let g = a.g.iter().map(|c| c.iter().map(&mut p).collect()).collect();
    let h = a.h.iter().map(&mut p).collect();
    (f, g, h)
}

/// The Lie derivatives of the benchmark, then CSE emission; returns the op count.
fn derive_and_emit(gr: &mut Graph, a: &Arm, (f, g, h): &Parsed) -> usize {
    let mut roots = Vec::new();
    for &hi in h {
        let lf = gr.lie_derivative(hi, f, &a.states);
        roots.push(lf);
        roots.push(gr.lie_derivative(lf, f, &a.states));
        for c in g {
            roots.push(gr.lie_derivative(lf, c, &a.states));
        }
    }
    let var = |n: &str| {
        let i = format_ident!("{}", n);
        quote!(#i)
    };
    let out = gr.emit_rust(
        &roots,
        &EmitOptions {
            var: &var,
            temp_prefix: "__mpc_t",
        },
    );
    out.ops
}

fn bench(c: &mut Criterion) {
    let a = arm();
    c.bench_function("two_link/parse+lie+emit", |b| {
        b.iter(|| {
            let mut gr = Graph::new();
            let p = parse(&mut gr, &a);
            black_box(derive_and_emit(&mut gr, &a, &p))
        })
    });
    let mut gr0 = Graph::new();
    let p = parse(&mut gr0, &a);
    c.bench_function("two_link/lie+emit", |b| {
        b.iter_batched(
            || gr0.clone(),
            |mut gr| black_box(derive_and_emit(&mut gr, &a, &p)),
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
