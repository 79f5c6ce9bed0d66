//! `#[normal_form_mpc(...)]` stacked under `#[control_affine]` → [`NfMpcDecl`].
//!
//! Only the keys are read here; their sizes are checked against the analysed model (Σr, the
//! number of inputs and outputs) in `synth/normal_form_mpc.rs`, where those are known, with the
//! error on the user's value.

use super::attr::{self, Args};
use super::ctxt::Ctxt;
use super::symbol::{self, Symbol};
use proc_macro2::Span;
use syn::Expr;

/// `later_stages = frozen | predicted`.
pub const LATER_STAGES: Symbol = Symbol("later_stages");

/// Every key `normal_form_mpc` accepts.
pub const KEYS: &[Symbol] = &[
    symbol::SAMPLE_TIME,
    symbol::HORIZON,
    symbol::Q,
    symbol::R,
    symbol::P,
    symbol::U_MIN,
    symbol::U_MAX,
    symbol::Y_MIN,
    symbol::Y_MAX,
    symbol::Y_REF,
    LATER_STAGES,
    symbol::MAX_ITERATIONS,
    symbol::SOFT_PENALTY,
    symbol::SOFT_WEIGHT,
];

/// A value with the expression it was read from (for errors found later).
#[derive(Clone)]
pub struct Valued<T> {
    /// The value.
    pub value: T,
    /// The user's tokens.
    pub expr: Expr,
}

/// How the input limits of the stages after the first are evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaterStages {
    /// A(x), b(x) frozen at the measured x(0) over the whole horizon.
    Frozen,
    /// A(x), b(x) along the previous step's predicted trajectory (x from z by Newton on Φ).
    Predicted,
}

/// The declaration's keys.
#[derive(Clone)]
pub struct NfMpcDecl {
    /// Span of the attribute (for missing keys).
    pub span: Span,
    /// Sample time T_s (s).
    pub ts: f64,
    /// Horizon N.
    pub horizon: usize,
    /// Diagonal weight on z (Σr entries).
    pub q: Valued<Vec<f64>>,
    /// Diagonal weight on v (one per output).
    pub r: Valued<Vec<f64>>,
    /// Diagonal terminal weight on z(N) (default: q).
    pub p: Option<Valued<Vec<f64>>>,
    /// Input limits (physical u).
    pub u_min: Option<Valued<Vec<f64>>>,
    /// Input limits (physical u).
    pub u_max: Option<Valued<Vec<f64>>>,
    /// Output bounds.
    pub y_min: Option<Valued<Vec<f64>>>,
    /// Output bounds.
    pub y_max: Option<Valued<Vec<f64>>>,
    /// Initial constant output reference.
    pub y_ref: Option<Valued<Vec<f64>>>,
    /// The default approximation of the later stages' limits, with its tokens.
    pub later: (LaterStages, Option<Expr>),
    /// Iteration limit of the QP solver.
    pub max_iterations: Option<u32>,
    /// Soft output bounds: (ρ, slack weight) with the tokens of `soft_penalty`.
    pub soft: Option<Valued<(f64, f64)>>,
}

fn list(cx: &Ctxt, args: &Args, key: Symbol, what: &str) -> Option<Valued<Vec<f64>>> {
    let arg = args.get(key)?;
    cx.ok(attr::number_list(&arg.value, what))
        .map(|value| Valued {
            value,
            expr: arg.value.clone(),
        })
}

fn positive_number(cx: &Ctxt, e: &Expr, msg: &str) -> Option<f64> {
    let v = cx.ok(attr::number(e))?;
    if v > 0.0 && v.is_finite() {
        Some(v)
    } else {
        cx.error_spanned_by(e, format!("{msg}, got {v}"));
        None
    }
}

/// `soft_penalty = ρ` (and optional `soft_weight = w`, default 1): soft output bounds.
fn soft(cx: &Ctxt, args: &Args) -> Option<Valued<(f64, f64)>> {
    let weight = args.get(symbol::SOFT_WEIGHT);
    let Some(arg) = args.get(symbol::SOFT_PENALTY) else {
        if let Some(wa) = weight {
            cx.error_spanned_by(
                &wa.key,
                "`soft_weight` needs `soft_penalty = …` (which makes the output bounds soft)",
            );
        }
        return None;
    };
    let rho = positive_number(
        cx,
        &arg.value,
        "the soft-bound penalty must be a positive number (larger than the bounds' multipliers, e.g. 1e4)",
    );
    let w = match weight {
        Some(wa) => positive_number(
            cx,
            &wa.value,
            "the slack weight must be a positive number (it keeps H positive definite)",
        ),
        None => Some(1.0),
    };
    Some(Valued {
        value: (rho?, w?),
        expr: arg.value.clone(),
    })
}

/// Reads the keys; every error goes into `cx`.
pub fn parse(cx: &Ctxt, args: &Args, span: Span) -> Option<NfMpcDecl> {
    args.check_keys(cx, "`normal_form_mpc`", KEYS);
    let ts = args
        .require(
            cx,
            span,
            symbol::SAMPLE_TIME,
            "the sample time T_s in seconds",
        )
        .and_then(|a| {
            let v = cx.ok(attr::number(&a.value))?;
            if !(v > 0.0 && v.is_finite()) {
                cx.error_spanned_by(
                    &a.value,
                    format!("the sample time must be a positive number of seconds, got {v}"),
                );
                return None;
            }
            Some(v)
        });
    let horizon = args
        .require(cx, span, symbol::HORIZON, "the prediction horizon N")
        .and_then(|a| {
            let n = cx.ok(attr::usize_lit(&a.value, "the horizon"))?;
            if n == 0 || n > 200 {
                cx.error_spanned_by(
                    &a.value,
                    format!("the horizon must be between 1 and 200 steps, got {n}"),
                );
                return None;
            }
            Some(n)
        });
    let q = args
        .require(
            cx,
            span,
            symbol::Q,
            "the diagonal weight on z = (y_1, ẏ_1, …), e.g. `q = [10.0, 1.0]`",
        )
        .and(list(cx, args, symbol::Q, "the weights on z"));
    let r = args
        .require(
            cx,
            span,
            symbol::R,
            "the diagonal weight on the virtual input v, one per output, e.g. `r = [0.1]`",
        )
        .and(list(cx, args, symbol::R, "the weights on v"));
    let later = match args.get(LATER_STAGES) {
        None => (LaterStages::Frozen, None),
        Some(a) => {
            let id = cx.ok(attr::keyword(
                &a.value,
                "approximation of the later stages' input limits",
                &["frozen", "predicted"],
            ));
            match id {
                Some(id) if id == "predicted" => (LaterStages::Predicted, Some(a.value.clone())),
                _ => (LaterStages::Frozen, Some(a.value.clone())),
            }
        }
    };
    let max_iterations = args
        .get(symbol::MAX_ITERATIONS)
        .and_then(|a| cx.ok(attr::usize_lit(&a.value, "the iteration limit")))
        .map(|v| v.min(u32::MAX as usize) as u32);
    Some(NfMpcDecl {
        span,
        ts: ts?,
        horizon: horizon?,
        q: q?,
        r: r?,
        p: list(cx, args, symbol::P, "the terminal weights on z(N)"),
        u_min: list(cx, args, symbol::U_MIN, "the lower input limits"),
        u_max: list(cx, args, symbol::U_MAX, "the upper input limits"),
        y_min: list(cx, args, symbol::Y_MIN, "the lower output bounds"),
        y_max: list(cx, args, symbol::Y_MAX, "the upper output bounds"),
        y_ref: list(cx, args, symbol::Y_REF, "the output reference"),
        later,
        max_iterations,
        soft: soft(cx, args),
    })
}
