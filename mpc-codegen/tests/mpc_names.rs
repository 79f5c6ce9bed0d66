//! `state_names`, `input_names`, `output_names` (issue 17.5): checked against the model, emitted
//! as `STATE_NAMES`/`INPUT_NAMES`/`OUTPUT_NAMES`, shown in the controller's rustdoc (A, B, C, Q,
//! R with named rows and columns, the bounds table) and in the report.

use mpc_codegen::emit::report::{Format, render};
use mpc_codegen::expand::{linear_mpc, report};
use quote::quote;

fn di(extra: proc_macro2::TokenStream) -> proc_macro2::TokenStream {
    quote!(
        a = [[1.0, 0.1], [0.0, 1.0]],
        b = [[0.005], [0.1]],
        c = [[1.0, 0.0]],
        q = diag(1.0, 0.5),
        r = [[0.1]],
        horizon = 5,
        u_min = [-1.0],
        u_max = [1.0],
        x_min = [-2.0, f64::NEG_INFINITY],
        x_max = [2.0, f64::INFINITY],
        #extra
    )
}

fn expand(args: proc_macro2::TokenStream) -> String {
    let item = syn::parse2(quote!(
        pub struct Cart;
    ))
    .unwrap();
    match linear_mpc::expand_struct(args, &item) {
        Ok(ts) => ts.to_string(),
        Err(e) => format!("ERROR: {e}"),
    }
}

#[test]
fn names_are_emitted_and_documented() {
    let s = expand(di(quote!(
        state_names = ["position", "velocity"],
        input_names = ["force"],
        output_names = ["position_out"]
    )));
    assert!(!s.contains("ERROR") && !s.contains("compile_error"), "{s}");
    assert!(s.contains("pub const STATE_NAMES"), "{s}");
    assert!(
        s.contains(r#"[& 'static str ; 2] = ["position" , "velocity"]"#),
        "{s}"
    );
    assert!(s.contains(r#"[& 'static str ; 1] = ["force"]"#), "{s}");
    assert!(s.contains(r#"["position_out"]"#), "{s}");
    // The rustdoc of the controller: the model with named rows and columns, the bounds.
    assert!(s.contains("# Model"), "{s}");
    assert!(
        s.contains("states `position`, `velocity`, inputs `force`"),
        "{s}"
    );
    assert!(s.contains("| u | `force` | -1 | 1 |"), "{s}");
    assert!(s.contains("| x | `position` | -2 | 2 |"), "{s}");
    // The velocity has no finite bound: no row.
    assert!(!s.contains("`velocity` | —"), "{s}");
    assert!(s.contains("velocity") && s.contains("0.005"), "{s}");
}

#[test]
fn default_names_are_x_u_y() {
    let s = expand(di(quote!()));
    assert!(s.contains(r#"["x1" , "x2"]"#), "{s}");
    assert!(s.contains(r#"["u1"]"#), "{s}");
    assert!(s.contains(r#"["y1"]"#), "{s}");
}

#[test]
fn wrong_names_are_refused_on_the_list() {
    let cases = [
        (
            quote!(state_names = ["p"]),
            "has 1 name(s), but the model has 2 states",
        ),
        (
            quote!(input_names = ["a", "b"]),
            "has 2 name(s), but the model has 1 inputs",
        ),
        (quote!(state_names = ["p", "p"]), "`p` is named twice"),
        (quote!(state_names = [p, v]), "expected a string literal"),
        (quote!(state_names = ["p", ""]), "must not be empty"),
        (quote!(input_names = "force"), "as a list in brackets"),
    ];
    for (extra, want) in cases {
        let s = expand(di(extra.clone()));
        assert!(s.contains(want), "{extra}: {s}");
    }
    let no_c = quote!(
        a = [[1.0]],
        b = [[1.0]],
        q = [[1.0]],
        r = [[1.0]],
        horizon = 2,
        output_names = ["y"]
    );
    let s = expand(no_c);
    assert!(s.contains("the controller has none"), "{s}");
}

#[test]
fn the_report_shows_names_weights_and_bounds() {
    let r = report::linear_mpc(
        di(quote!(
            state_names = ["position", "velocity"],
            input_names = ["force"]
        )),
        quote!(
            pub struct Cart;
        ),
    )
    .unwrap();
    assert_eq!(r.states, ["position", "velocity"]);
    let json = render(std::slice::from_ref(&r), Format::Json);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mpc = &v["items"][0]["mpc"];
    assert_eq!(
        mpc["state_names"],
        serde_json::json!(["position", "velocity"])
    );
    assert_eq!(mpc["Q"], serde_json::json!([[1.0, 0.0], [0.0, 0.5]]));
    assert_eq!(mpc["R"], serde_json::json!([[0.1]]));
    let b = &mpc["bounds"];
    assert_eq!(
        b[0],
        serde_json::json!({"kind": "u", "name": "force", "min": -1.0, "max": 1.0})
    );
    assert_eq!(b[1]["name"], "position");
    assert_eq!(b.as_array().unwrap().len(), 2);
    let md = render(std::slice::from_ref(&r), Format::Markdown);
    assert!(md.contains("bound on x `position`: min -2, max 2"), "{md}");
    assert!(md.contains("Q =") && md.contains("R ="), "{md}");
}
