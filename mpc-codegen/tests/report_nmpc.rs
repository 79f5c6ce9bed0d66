//! `mpc-codegen report` of a `#[nonlinear_mpc]` stacked under `#[control_affine]`: the NLP's
//! horizon, sampling, weights, terminal weight and limits, in JSON and markdown (issue 14).

use mpc_codegen::emit::report::{Format, render};
use mpc_codegen::expand::report;
use quote::quote;

fn pendulum() -> mpc_codegen::emit::report::ItemReport {
    report::control_affine(
        quote!(
            state = [x1, x2],
            input = [u],
            f = [x2, -9.81 * x1.sin()],
            g = [0.0, 1.0],
            output = [x1],
            poles = [-1.0, -1.5]
        ),
        quote!(
            #[mpc::nonlinear_mpc(
                sample_time = 0.05, horizon = 10, substeps = 2, q = [10.0, 1.0], r = [0.05],
                u_min = [-5.0], u_max = [5.0], x_min = [-1.0, -4.0], x_max = [1.0, 4.0]
            )]
            pub struct P;
        ),
    )
    .unwrap()
}

#[test]
fn json_has_the_nlp() {
    let r = pendulum();
    let v: serde_json::Value =
        serde_json::from_str(&render(std::slice::from_ref(&r), Format::Json)).unwrap();
    let n = &v["items"][0]["nonlinear_mpc"];
    assert_eq!(n["horizon"], 10);
    assert_eq!(n["substeps"], 2);
    assert_eq!(n["sample_time"], 0.05);
    assert_eq!(n["Q_diag"], serde_json::json!([10.0, 1.0]));
    assert_eq!(n["R_diag"], serde_json::json!([0.05]));
    assert_eq!(n["u_min"], serde_json::json!([-5.0]));
    assert_eq!(n["u_max"], serde_json::json!([5.0]));
    // One row per finite side: x1 ≤ 1, −x1 ≤ 1, x2 ≤ 4, −x2 ≤ 4.
    let rows = n["state_bounds"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert!(
        rows.iter()
            .any(|r| r["state"] == 1 && r["sign"] == -1.0 && r["bound"] == 4.0)
    );
    // P is n × n and symmetric.
    let p = n["P"].as_array().unwrap();
    assert_eq!(p.len(), 2);
    assert_eq!(p[0][1], p[1][0]);
}

#[test]
fn markdown_has_the_section() {
    let md = render(&[pendulum()], Format::Markdown);
    assert!(
        md.contains("## Nonlinear MPC (SQP, real-time iterations)"),
        "{md}"
    );
    assert!(
        md.contains("horizon N = 10, T_s = 0.05 s, 2 RK4 substeps"),
        "{md}"
    );
    assert!(md.contains("input 1: min -5, max 5"), "{md}");
    assert!(md.contains("state bound: −x2 ≤ 4"), "{md}");
}

#[test]
fn items_without_it_have_none() {
    let r = report::control_affine(
        quote!(
            state = [x1],
            input = [u],
            f = [-x1],
            g = [1.0],
            output = [x1],
            poles = [-1.0]
        ),
        quote!(
            pub struct Q;
        ),
    )
    .unwrap();
    assert!(r.nmpc.is_none());
}

#[test]
fn rate_limits_and_soft_bounds_are_reported() {
    let r = report::control_affine(
        quote!(
            state = [x1, x2],
            input = [u],
            f = [x2, -9.81 * x1.sin()],
            g = [0.0, 1.0],
            output = [x1],
            poles = [-1.0, -1.5]
        ),
        quote!(
            #[mpc::nonlinear_mpc(
                sample_time = 0.05, horizon = 10, q = [10.0, 1.0], r = [0.05],
                du_min = [-0.5], du_max = [0.25], x_max = [1.0, 4.0],
                soft_penalty = 500.0, soft_weight = 2.0
            )]
            pub struct P;
        ),
    )
    .unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&render(std::slice::from_ref(&r), Format::Json)).unwrap();
    let n = &v["items"][0]["nonlinear_mpc"];
    assert_eq!(n["du_min"], serde_json::json!([-0.5]));
    assert_eq!(n["du_max"], serde_json::json!([0.25]));
    assert_eq!(n["soft_bounds"]["penalty"], 500.0);
    assert_eq!(n["soft_bounds"]["weight"], 2.0);
    let md = render(&[r], Format::Markdown);
    assert!(
        md.contains("input 1 rate u_k − u_(k−1): min -0.5, max 0.25"),
        "{md}"
    );
    assert!(
        md.contains("state bounds soft: penalty ρ = 500, slack weight w = 2"),
        "{md}"
    );
    assert!(md.contains("du_min ≤ u_k − u_{k−1} ≤ du_max"), "{md}");
    // Without them: no rate line, hard bounds, `soft_bounds` null.
    let md = render(&[pendulum()], Format::Markdown);
    assert!(!md.contains(" rate u_k"), "{md}");
    assert!(md.contains("(hard)"), "{md}");
}
