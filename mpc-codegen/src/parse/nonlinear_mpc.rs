//! `#[nonlinear_mpc(...)]` stacked under `#[control_affine]` → [`NmpcDecl`].
//!
//! Only the keys are read here; their sizes are checked against the model (n states, m inputs)
//! in `synth/nonlinear_mpc.rs`, with the error on the user's value.

use super::attr::{self, Args};
use super::ctxt::Ctxt;
use super::normal_form_mpc::Valued;
use super::symbol::{self, Symbol};
use proc_macro2::Span;
use syn::Expr;

/// `substeps = M`: RK4 substeps per sample.
pub const SUBSTEPS: Symbol = Symbol("substeps");
/// `sqp_iterations = K`: the iteration limit of the converge mode.
pub const SQP_ITERATIONS: Symbol = Symbol("sqp_iterations");
/// `tolerance = ε`: the converge mode's step tolerance.
pub const TOLERANCE: Symbol = Symbol("tolerance");

/// Every key `nonlinear_mpc` accepts.
pub const KEYS: &[Symbol] = &[
    symbol::SAMPLE_TIME,
    symbol::HORIZON,
    symbol::Q,
    symbol::R,
    symbol::P,
    symbol::TERMINAL,
    symbol::U_MIN,
    symbol::U_MAX,
    symbol::X_MIN,
    symbol::X_MAX,
    symbol::DU_MIN,
    symbol::DU_MAX,
    symbol::SOFT_PENALTY,
    symbol::SOFT_WEIGHT,
    symbol::X_REF,
    symbol::U_REF,
    SUBSTEPS,
    SQP_ITERATIONS,
    TOLERANCE,
    symbol::MAX_ITERATIONS,
];

/// The terminal weight.
#[derive(Clone)]
pub enum Terminal {
    /// diag(q) (no key).
    Stage,
    /// `p = [..]`: a diagonal.
    Diagonal(Valued<Vec<f64>>),
    /// `terminal = riccati`: the DARE of Φ linearised at the operating point.
    Riccati(Expr),
}

/// The declaration's keys.
#[derive(Clone)]
pub struct NmpcDecl {
    /// Span of the attribute (for missing keys).
    pub span: Span,
    /// Sample time T_s (s).
    pub ts: f64,
    /// Horizon N.
    pub horizon: usize,
    /// RK4 substeps M (default 1).
    pub substeps: usize,
    /// diag Q (n entries).
    pub q: Valued<Vec<f64>>,
    /// diag R (m entries).
    pub r: Valued<Vec<f64>>,
    /// Terminal weight.
    pub terminal: Terminal,
    /// Input limits.
    pub u_min: Option<Valued<Vec<f64>>>,
    /// Input limits.
    pub u_max: Option<Valued<Vec<f64>>>,
    /// State bounds (stages 1..N).
    pub x_min: Option<Valued<Vec<f64>>>,
    /// State bounds.
    pub x_max: Option<Valued<Vec<f64>>>,
    /// Input-rate limits on u_k − u_{k−1} (u_{−1}: the input applied last).
    pub du_min: Option<Valued<Vec<f64>>>,
    /// See `du_min`.
    pub du_max: Option<Valued<Vec<f64>>>,
    /// Soft state bounds: (penalty ρ, slack weight w), as `linear_mpc`'s `soft_penalty`,
    /// `soft_weight`.
    pub soft: Option<super::Spanned<(f64, f64)>>,
    /// State reference (default: the operating point).
    pub x_ref: Option<Valued<Vec<f64>>>,
    /// Input reference (default: the operating input).
    pub u_ref: Option<Valued<Vec<f64>>>,
    /// Iteration limit of the converge mode.
    pub sqp_iterations: Option<u32>,
    /// Step tolerance of the converge mode.
    pub tolerance: Option<f64>,
    /// Iteration limit of the QP solver.
    pub max_iterations: Option<u32>,
}

fn list(cx: &Ctxt, args: &Args, key: Symbol, what: &str, bounds: bool) -> Option<Valued<Vec<f64>>> {
    let arg = args.get(key)?;
    let v = if bounds {
        attr::bound_list(&arg.value, what)
    } else {
        attr::number_list(&arg.value, what)
    };
    cx.ok(v).map(|value| Valued {
        value,
        expr: arg.value.clone(),
    })
}

fn count(cx: &Ctxt, args: &Args, key: Symbol, what: &str, max: usize) -> Option<usize> {
    let a = args.get(key)?;
    let v = cx.ok(attr::usize_lit(&a.value, what))?;
    if v == 0 || v > max {
        cx.error_spanned_by(
            &a.value,
            format!("{what} must be between 1 and {max}, got {v}"),
        );
        return None;
    }
    Some(v)
}

fn terminal(cx: &Ctxt, args: &Args) -> Terminal {
    let p = list(cx, args, symbol::P, "the terminal weights on x(N)", false);
    match (args.get(symbol::TERMINAL), p) {
        (Some(t), p) => {
            if p.is_some() {
                cx.error_spanned_by(
                    &t.key,
                    "give either `p = [..]` (a diagonal terminal weight) or `terminal = riccati`, not both",
                );
            }
            let _ = cx.ok(attr::keyword(&t.value, "terminal weight", &["riccati"]));
            Terminal::Riccati(t.value.clone())
        }
        (None, Some(p)) => Terminal::Diagonal(p),
        (None, None) => Terminal::Stage,
    }
}

/// The sample time, positive and finite.
fn sample_time(cx: &Ctxt, args: &Args, span: Span) -> Option<f64> {
    args.require(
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
    })
}

/// Reads the keys; every error goes into `cx`.
pub fn parse(cx: &Ctxt, args: &Args, span: Span) -> Option<NmpcDecl> {
    args.check_keys(cx, "`nonlinear_mpc`", KEYS);
    let ts = sample_time(cx, args, span);
    let horizon = args
        .require(cx, span, symbol::HORIZON, "the prediction horizon N")
        .and_then(|_| count(cx, args, symbol::HORIZON, "the horizon", 200));
    let q = args
        .require(
            cx,
            span,
            symbol::Q,
            "the diagonal state weight, one per state, e.g. `q = [10.0, 1.0]`",
        )
        .and(list(cx, args, symbol::Q, "the state weights", false));
    let r = args
        .require(
            cx,
            span,
            symbol::R,
            "the diagonal input weight, one per input, e.g. `r = [0.1]`",
        )
        .and(list(cx, args, symbol::R, "the input weights", false));
    let substeps = match args.get(SUBSTEPS) {
        None => Some(1),
        Some(_) => count(cx, args, SUBSTEPS, "the number of RK4 substeps", 1000),
    };
    let sqp_iterations = args
        .get(SQP_ITERATIONS)
        .and_then(|_| count(cx, args, SQP_ITERATIONS, "the SQP iteration limit", 100_000))
        .map(|v| v as u32);
    let tolerance = args.get(TOLERANCE).and_then(|a| {
        let v = cx.ok(attr::number(&a.value))?;
        if !(v > 0.0 && v < 1.0) {
            cx.error_spanned_by(
                &a.value,
                format!("the SQP tolerance must be a number in (0, 1), e.g. 1e-10, got {v}"),
            );
            return None;
        }
        Some(v)
    });
    let max_iterations = args
        .get(symbol::MAX_ITERATIONS)
        .and_then(|a| cx.ok(attr::usize_lit(&a.value, "the iteration limit")))
        .map(|v| v.min(u32::MAX as usize) as u32);
    let terminal = terminal(cx, args);
    Some(NmpcDecl {
        span,
        ts: ts?,
        horizon: horizon?,
        substeps: substeps?,
        q: q?,
        r: r?,
        terminal,
        u_min: list(cx, args, symbol::U_MIN, "the lower input limits", true),
        u_max: list(cx, args, symbol::U_MAX, "the upper input limits", true),
        x_min: list(cx, args, symbol::X_MIN, "the lower state bounds", true),
        x_max: list(cx, args, symbol::X_MAX, "the upper state bounds", true),
        du_min: list(
            cx,
            args,
            symbol::DU_MIN,
            "the input-rate lower bounds",
            true,
        ),
        du_max: list(
            cx,
            args,
            symbol::DU_MAX,
            "the input-rate upper bounds",
            true,
        ),
        soft: super::mpc::parse_soft(cx, args),
        x_ref: list(cx, args, symbol::X_REF, "the state reference", false),
        u_ref: list(cx, args, symbol::U_REF, "the input reference", false),
        sqp_iterations,
        tolerance,
        max_iterations,
    })
}
