//! `#[linear_mpc(...)]` → [`MpcDecl`]: the arguments read and checked for shape, every value
//! kept with the user's tokens so later stages can point at them.

use super::attr::{self, Args, Matrix};
use super::ctxt::Ctxt;
use super::symbol::{self, Symbol};
use proc_macro2::Span;
use syn::Expr;

pub use super::Spanned;

/// Where (A, B) come from in the declaration.
#[derive(Clone)]
pub enum DeclModel {
    /// `a = …, b = …`: discrete (2.112).
    Discrete {
        /// A.
        a: Spanned<Matrix>,
        /// B.
        b: Spanned<Matrix>,
    },
    /// `a_c = …, b_c = …, sample_time = …`: continuous, discretised by ZOH.
    Continuous {
        /// A_c.
        a_c: Spanned<Matrix>,
        /// B_c.
        b_c: Spanned<Matrix>,
        /// Sample time.
        ts: Box<Spanned<f64>>,
    },
    /// The model comes from another macro (`control_affine`); only `sample_time` may be given.
    External {
        /// Sample time, if written in this attribute.
        ts: Option<Box<Spanned<f64>>>,
    },
}

/// The terminal ingredient.
#[derive(Clone, Debug, PartialEq)]
pub enum Terminal {
    /// P from the discrete Riccati equation (default).
    Riccati,
    /// No terminal weight: the seed's indexing X = x(0..N−1) (2.127).
    None,
    /// Terminal equality x(N) = x_r (2.117).
    Equality,
    /// `p = [[…]]`.
    Given(Matrix),
}

/// A `#[linear_mpc]` declaration.
#[derive(Clone)]
pub struct MpcDecl {
    /// Span of the whole attribute (for errors about missing arguments).
    pub span: Span,
    /// The model source.
    pub model: DeclModel,
    /// Output matrix C (ny×n).
    pub c: Option<Spanned<Matrix>>,
    /// State weight Q.
    pub q: Spanned<Matrix>,
    /// Input weight R.
    pub r: Spanned<Matrix>,
    /// Terminal ingredient, and the tokens that chose it (if written).
    pub terminal: Terminal,
    /// Tokens of `terminal = …` or `p = …`.
    pub terminal_expr: Option<Expr>,
    /// Horizon N ≥ 1.
    pub horizon: Spanned<usize>,
    /// Input bounds (2.115).
    pub u_min: Option<Spanned<Vec<f64>>>,
    /// Upper input bounds.
    pub u_max: Option<Spanned<Vec<f64>>>,
    /// State bounds.
    pub x_min: Option<Spanned<Vec<f64>>>,
    /// Upper state bounds.
    pub x_max: Option<Spanned<Vec<f64>>>,
    /// Lower corner of the box of states x(0) the rows are pruned for (`x0_min`).
    pub x0_min: Option<Spanned<Vec<f64>>>,
    /// Upper corner of that box (`x0_max`).
    pub x0_max: Option<Spanned<Vec<f64>>>,
    /// Output bounds.
    pub y_min: Option<Spanned<Vec<f64>>>,
    /// Upper output bounds.
    pub y_max: Option<Spanned<Vec<f64>>>,
    /// Rate bounds.
    pub du_min: Option<Spanned<Vec<f64>>>,
    /// Upper rate bounds.
    pub du_max: Option<Spanned<Vec<f64>>>,
    /// Initial state reference.
    pub x_ref: Option<Spanned<Vec<f64>>>,
    /// Initial input reference.
    pub u_ref: Option<Spanned<Vec<f64>>>,
    /// Initial output reference.
    pub y_ref: Option<Spanned<Vec<f64>>>,
    /// Run-time references enabled.
    pub tracking: bool,
    /// Offset-free tracking (tokens of the flag).
    pub offset_free: Option<Expr>,
    /// Soft state/output bounds: (linear penalty ρ, quadratic weight).
    pub soft: Option<Spanned<(f64, f64)>>,
    /// Prestabilisation u = −Kx + v.
    pub prestabilize: Option<Expr>,
    /// QP iteration limit.
    pub max_iterations: Option<u32>,
    /// Largest accepted cond(H).
    pub max_condition: f64,
    /// Emit the `#[cfg(test)]` self-check module.
    pub self_check: bool,
    /// No warning for a controller too large for a thread's stack (`allow_large = true`).
    pub allow_large: bool,
    /// Accept unstable modes the input cannot reach or Q does not see (`allow_unstable_modes`).
    pub allow_unstable_modes: bool,
    /// `preview = true`: a state reference per stage (`step_with_preview`).
    pub preview: Option<Expr>,
    /// `extern "C"` entry points requested (`c_api = …`).
    pub c_api: Option<super::capi::CApi>,
    /// The steady-state Kalman filter (`observer = kalman`, `process_noise`, …), if declared.
    pub kalman: Option<KalmanDecl>,
    /// `state_names`, `input_names`, `output_names`, as written (their lengths are checked
    /// against the model in [`crate::synth::names`]).
    pub names: DeclNames,
}

/// `observer = kalman, process_noise = …, measurement_noise = …[, disturbance_noise = …]`:
/// the covariances as written (a flat list is a diagonal), checked against the model's sizes
/// in `synth::kalman`.
#[derive(Clone)]
pub struct KalmanDecl {
    /// The tokens that asked for the filter (`observer = kalman`, else the first noise key's
    /// value), for errors about the filter as a whole.
    pub at: Expr,
    /// W, covariance of the process noise on x(k+1) = Ax + Bu + w.
    pub process: Spanned<Matrix>,
    /// V, covariance of the measurement noise on y = Cx + v.
    pub measurement: Spanned<Matrix>,
    /// W_d, covariance of the disturbance's random walk d(k+1) = d(k) + w_d (offset-free).
    pub disturbance: Option<Spanned<Matrix>>,
}

/// The names a declaration gives its states, inputs and outputs.
#[derive(Clone, Default)]
pub struct DeclNames {
    /// `state_names = […]`.
    pub states: Option<Spanned<Vec<String>>>,
    /// `input_names = […]`.
    pub inputs: Option<Spanned<Vec<String>>>,
    /// `output_names = […]`.
    pub outputs: Option<Spanned<Vec<String>>>,
}

/// Every argument `#[linear_mpc]` accepts.
pub const KEYS: &[Symbol] = &[
    symbol::A,
    symbol::B,
    symbol::C,
    symbol::A_C,
    symbol::B_C,
    symbol::SAMPLE_TIME,
    symbol::Q,
    symbol::R,
    symbol::P,
    symbol::TERMINAL,
    symbol::HORIZON,
    symbol::U_MIN,
    symbol::U_MAX,
    symbol::X_MIN,
    symbol::X_MAX,
    symbol::X0_MIN,
    symbol::X0_MAX,
    symbol::Y_MIN,
    symbol::Y_MAX,
    symbol::DU_MIN,
    symbol::DU_MAX,
    symbol::X_REF,
    symbol::U_REF,
    symbol::Y_REF,
    symbol::TRACKING,
    symbol::OFFSET_FREE,
    symbol::SOFT_PENALTY,
    symbol::SOFT_WEIGHT,
    symbol::PRESTABILIZE,
    symbol::MAX_ITERATIONS,
    symbol::MAX_CONDITION,
    symbol::SELF_CHECK,
    symbol::ALLOW_LARGE,
    symbol::ALLOW_UNSTABLE_MODES,
    symbol::PREVIEW,
    symbol::OBSERVER,
    symbol::PROCESS_NOISE,
    symbol::MEASUREMENT_NOISE,
    symbol::DISTURBANCE_NOISE,
    symbol::STATE_NAMES,
    symbol::INPUT_NAMES,
    symbol::OUTPUT_NAMES,
    symbol::C_API,
];

fn spanned<T>(
    cx: &Ctxt,
    args: &Args,
    key: Symbol,
    f: impl FnOnce(&Expr) -> syn::Result<T>,
) -> Option<Spanned<T>> {
    let arg = args.get(key)?;
    cx.ok(f(&arg.value)).map(|value| Spanned {
        value,
        expr: arg.value.clone(),
    })
}

fn flag(cx: &Ctxt, args: &Args, key: Symbol, what: &str) -> Option<Expr> {
    let arg = args.get(key)?;
    match cx.ok(attr::bool_lit(&arg.value, what)) {
        Some(true) => Some(arg.value.clone()),
        _ => None,
    }
}

/// `soft_penalty = ρ` (with `soft_weight`, default 1): soft state/output bounds with an exact
/// penalty. Errors go to `cx`.
pub(crate) fn parse_soft(cx: &Ctxt, args: &Args) -> Option<Spanned<(f64, f64)>> {
    match args.get(symbol::SOFT_PENALTY) {
        Some(arg) => {
            let rho = cx.ok(attr::number(&arg.value).and_then(|v| {
                if v > 0.0 {
                    Ok(v)
                } else {
                    Err(syn::Error::new_spanned(
                        &arg.value,
                        "the soft-constraint penalty must be positive (it should exceed the constraint multipliers, e.g. 1e4)",
                    ))
                }
            }));
            let w = match args.get(symbol::SOFT_WEIGHT) {
                Some(wa) => cx.ok(attr::number(&wa.value).and_then(|v| {
                    if v > 0.0 {
                        Ok(v)
                    } else {
                        Err(syn::Error::new_spanned(
                            &wa.value,
                            "the slack weight must be positive (it keeps H positive definite)",
                        ))
                    }
                })),
                None => Some(1.0),
            };
            match (rho, w) {
                (Some(rho), Some(w)) => Some(Spanned {
                    value: (rho, w),
                    expr: arg.value.clone(),
                }),
                _ => None,
            }
        }
        None => {
            if let Some(wa) = args.get(symbol::SOFT_WEIGHT) {
                cx.error_spanned_by(
                    &wa.key,
                    "`soft_weight` needs `soft_penalty = …` (which enables soft state/output bounds)",
                );
            }
            None
        }
    }
}

/// A matrix argument (`flat_is_column`: a flat list is one column, as for B).
fn matrix(
    cx: &Ctxt,
    args: &Args,
    key: Symbol,
    what: &'static str,
    flat_is_column: bool,
) -> Option<Spanned<Matrix>> {
    spanned(cx, args, key, |e| {
        attr::number_matrix(e, what, flat_is_column)
    })
}

/// Parses the arguments of `#[linear_mpc(...)]`. With `external_model`, the model comes from
/// another macro and `a`, `b`, `a_c`, `b_c` are refused. Errors go to `cx`; `None` when the
/// declaration is unusable.
pub fn parse(args: &Args, cx: &Ctxt, span: Span, external_model: bool) -> Option<MpcDecl> {
    args.check_keys(cx, "`linear_mpc`", KEYS);
    let bounds =
        |key: Symbol, what: &'static str| spanned(cx, args, key, |e| attr::bound_list(e, what));
    let list =
        |key: Symbol, what: &'static str| spanned(cx, args, key, |e| attr::number_list(e, what));

    let model = parse_model(cx, args, span, external_model);
    let c = matrix(cx, args, symbol::C, "C", false);
    let q = args
        .require(cx, span, symbol::Q, "the state weight Q of (2.111)")
        .and_then(|_| matrix(cx, args, symbol::Q, "Q", false));
    let r = args
        .require(cx, span, symbol::R, "the input weight R of (2.111)")
        .and_then(|_| matrix(cx, args, symbol::R, "R", false));
    let horizon = parse_horizon(cx, args, span);
    let (terminal, terminal_expr) = parse_terminal(cx, args);
    let soft = parse_soft(cx, args);
    let (max_iterations, max_condition) = parse_limits(cx, args);

    // Every remaining argument is read before any early return, so all errors are reported.
    let u_min = bounds(symbol::U_MIN, "input lower bounds");
    let u_max = bounds(symbol::U_MAX, "input upper bounds");
    let x_min = bounds(symbol::X_MIN, "state lower bounds");
    let x_max = bounds(symbol::X_MAX, "state upper bounds");
    let y_min = bounds(symbol::Y_MIN, "output lower bounds");
    let y_max = bounds(symbol::Y_MAX, "output upper bounds");
    let du_min = bounds(symbol::DU_MIN, "input-rate lower bounds");
    let du_max = bounds(symbol::DU_MAX, "input-rate upper bounds");
    let x0_min = list(symbol::X0_MIN, "the lower corner of the box of states x(0)");
    let x0_max = list(symbol::X0_MAX, "the upper corner of the box of states x(0)");
    let x_ref = list(symbol::X_REF, "the state reference");
    let u_ref = list(symbol::U_REF, "the input reference");
    let y_ref = list(symbol::Y_REF, "the output reference");
    let tracking = flag(cx, args, symbol::TRACKING, "`tracking`").is_some();
    let offset_free = flag(cx, args, symbol::OFFSET_FREE, "`offset_free`");
    let prestabilize = flag(cx, args, symbol::PRESTABILIZE, "`prestabilize`");
    let self_check = flag(cx, args, symbol::SELF_CHECK, "`self_check`").is_some();
    let allow_large = flag(cx, args, symbol::ALLOW_LARGE, "`allow_large`").is_some();
    let preview = flag(cx, args, symbol::PREVIEW, "`preview`");
    let allow_unstable_modes = flag(
        cx,
        args,
        symbol::ALLOW_UNSTABLE_MODES,
        "`allow_unstable_modes`",
    )
    .is_some();
    let c_api = super::capi::parse(cx, args, "controller's name in snake case");
    let kalman = parse_kalman(cx, args, span);
    let names = parse_names(cx, args);
    let decl = MpcDecl {
        span,
        model: model?,
        c,
        q: q?,
        r: r?,
        terminal,
        terminal_expr,
        horizon: horizon?,
        u_min,
        u_max,
        x_min,
        x_max,
        x0_min,
        x0_max,
        y_min,
        y_max,
        du_min,
        du_max,
        x_ref,
        u_ref,
        y_ref,
        tracking,
        offset_free,
        soft,
        prestabilize,
        max_iterations,
        max_condition,
        self_check,
        allow_large,
        allow_unstable_modes,
        preview,
        c_api,
        kalman,
        names,
    };
    Some(decl)
}

/// A covariance: `[[…], …]` or `diag(…)` as a matrix, a flat list `[w1, w2, …]` as its diagonal.
fn covariance(e: &Expr, what: &'static str) -> syn::Result<Matrix> {
    if let Expr::Array(a) = attr::unparen(e)
        && !a.elems.is_empty()
        && !a
            .elems
            .iter()
            .any(|x| matches!(attr::unparen(x), Expr::Array(_)))
    {
        let d = attr::number_list(e, what)?;
        let n = d.len();
        let mut data = vec![0.0; n * n];
        for (i, v) in d.iter().enumerate() {
            data[i * n + i] = *v;
        }
        return Ok(Matrix {
            rows: n,
            cols: n,
            data,
        });
    }
    attr::number_matrix(e, what, false)
}

/// The Kalman filter's keys: `observer = kalman` (implied by the noise keys), `process_noise`
/// and `measurement_noise` (both required), `disturbance_noise` (with `offset_free`). Errors go
/// to `cx`; `None` without a filter or when a key is unusable.
fn parse_kalman(cx: &Ctxt, args: &Args, span: Span) -> Option<KalmanDecl> {
    let observer = args.get(symbol::OBSERVER).and_then(|arg| {
        let words = [symbol::KALMAN.as_str()];
        cx.ok(attr::keyword(&arg.value, "observer", &words))
            .map(|_| arg.value.clone())
    });
    let cov = |key: Symbol, what: &'static str| spanned(cx, args, key, |e| covariance(e, what));
    let process = cov(symbol::PROCESS_NOISE, "the process-noise covariance W");
    let measurement = cov(
        symbol::MEASUREMENT_NOISE,
        "the measurement-noise covariance V",
    );
    let disturbance = cov(
        symbol::DISTURBANCE_NOISE,
        "the disturbance-noise covariance W_d",
    );
    let wanted = args.get(symbol::OBSERVER).is_some()
        || args.get(symbol::PROCESS_NOISE).is_some()
        || args.get(symbol::MEASUREMENT_NOISE).is_some()
        || args.get(symbol::DISTURBANCE_NOISE).is_some();
    if !wanted {
        return None;
    }
    let at = observer
        .clone()
        .or_else(|| process.as_ref().map(|s| s.expr.clone()))
        .or_else(|| measurement.as_ref().map(|s| s.expr.clone()))
        .or_else(|| disturbance.as_ref().map(|s| s.expr.clone()));
    for (key, what) in [
        (
            symbol::PROCESS_NOISE,
            "the process-noise covariance W of x(k+1) = Ax + Bu + w (a list is its diagonal, one entry per state)",
        ),
        (
            symbol::MEASUREMENT_NOISE,
            "the measurement-noise covariance V of y = Cx + v (a list is its diagonal, one entry per row of `c`)",
        ),
    ] {
        if args.get(key).is_none() {
            cx.error_at(
                span,
                format!("missing argument `{key} = …` for the Kalman filter ({what})"),
            );
        }
    }
    Some(KalmanDecl {
        at: at?,
        process: process?,
        measurement: measurement?,
        disturbance,
    })
}

/// `state_names`, `input_names`, `output_names`: lists of string literals.
pub fn parse_names(cx: &Ctxt, args: &Args) -> DeclNames {
    let names =
        |key: Symbol, what: &'static str| spanned(cx, args, key, |e| attr::name_list(e, what));
    DeclNames {
        states: names(symbol::STATE_NAMES, "state names"),
        inputs: names(symbol::INPUT_NAMES, "input names"),
        outputs: names(symbol::OUTPUT_NAMES, "output names"),
    }
}

/// The model: external (from `control_affine`), discrete `a`, `b`, or continuous `a_c`, `b_c`,
/// `sample_time`.
fn parse_model(cx: &Ctxt, args: &Args, span: Span, external_model: bool) -> Option<DeclModel> {
    let ts = spanned(cx, args, symbol::SAMPLE_TIME, |e| {
        let v = attr::number(e)?;
        if v <= 0.0 {
            return Err(syn::Error::new_spanned(
                e,
                format!("the sample time must be positive, got {v}"),
            ));
        }
        Ok(v)
    });
    let has = |k: Symbol| args.get(k);
    if external_model {
        for k in [symbol::A, symbol::B, symbol::A_C, symbol::B_C] {
            if let Some(a) = has(k) {
                cx.error_spanned_by(
                    &a.key,
                    format!(
                        "`{k}` cannot be given here: the model comes from `control_affine` (linearised at its operating point)"
                    ),
                );
            }
        }
        Some(DeclModel::External {
            ts: ts.map(Box::new),
        })
    } else if has(symbol::A).is_some() || has(symbol::B).is_some() {
        discrete_model(cx, args, span)
    } else if has(symbol::A_C).is_some() || has(symbol::B_C).is_some() {
        continuous_model(cx, args, span, ts)
    } else if let Some(ts) = has(symbol::SAMPLE_TIME) {
        cx.error_spanned_by(
            &ts.key,
            "`sample_time` without a model: a model from `#[control_affine]` reaches only an attribute named \
             `linear_mpc` written directly below `#[control_affine]` (`#[mpc::linear_mpc(…)]` or `#[linear_mpc(…)]`; \
             a renamed import such as `use mpc::linear_mpc as lmpc` is not recognised); otherwise give the \
             continuous model `a_c = [[…]], b_c = [[…]]` with it",
        );
        None
    } else {
        cx.error_at(
            span,
            "missing model: give `a = [[…]], b = [[…]]` (discrete, (2.112)) or `a_c = [[…]], b_c = [[…]], sample_time = …` (continuous)",
        );
        None
    }
}

/// `a = …, b = …` (2.112).
fn discrete_model(cx: &Ctxt, args: &Args, span: Span) -> Option<DeclModel> {
    for k in [symbol::A_C, symbol::B_C, symbol::SAMPLE_TIME] {
        if let Some(a) = args.get(k) {
            cx.error_spanned_by(
                &a.key,
                format!(
                    "`{k}` cannot be combined with the discrete `a`/`b`: give either `a`, `b` (discrete) or `a_c`, `b_c`, `sample_time` (continuous, discretised by zero-order hold)"
                ),
            );
        }
    }
    let a = args.require(
        cx,
        span,
        symbol::A,
        "the discrete state matrix A of x(k+1) = Ax(k) + Bu(k)",
    );
    let b = args.require(
        cx,
        span,
        symbol::B,
        "the discrete input matrix B of x(k+1) = Ax(k) + Bu(k)",
    );
    let (a, b) = (a.is_some(), b.is_some());
    let a = if a {
        matrix(cx, args, symbol::A, "A", false)
    } else {
        None
    };
    let b = if b {
        matrix(cx, args, symbol::B, "B", true)
    } else {
        None
    };
    match (a, b) {
        (Some(a), Some(b)) => Some(DeclModel::Discrete { a, b }),
        _ => None,
    }
}

/// `a_c = …, b_c = …, sample_time = …`, discretised by zero-order hold.
fn continuous_model(
    cx: &Ctxt,
    args: &Args,
    span: Span,
    ts: Option<Spanned<f64>>,
) -> Option<DeclModel> {
    let ok = args
        .require(cx, span, symbol::A_C, "the continuous state matrix A_c")
        .is_some()
        & args
            .require(cx, span, symbol::B_C, "the continuous input matrix B_c")
            .is_some()
        & args
            .require(
                cx,
                span,
                symbol::SAMPLE_TIME,
                "the sample time of the zero-order hold",
            )
            .is_some();
    let a_c = matrix(cx, args, symbol::A_C, "A_c", false);
    let b_c = matrix(cx, args, symbol::B_C, "B_c", true);
    match (ok, a_c, b_c, ts) {
        (true, Some(a_c), Some(b_c), Some(ts)) => Some(DeclModel::Continuous {
            a_c,
            b_c,
            ts: Box::new(ts),
        }),
        _ => None,
    }
}

/// `horizon = N`, 1 ≤ N ≤ 1000.
fn parse_horizon(cx: &Ctxt, args: &Args, span: Span) -> Option<Spanned<usize>> {
    args.require(cx, span, symbol::HORIZON, "the horizon N of (2.113)")
        .and_then(|_| {
            spanned(cx, args, symbol::HORIZON, |e| {
                let n = attr::usize_lit(e, "the horizon")?;
                if n == 0 {
                    return Err(syn::Error::new_spanned(
                        e,
                        "the horizon must be at least 1: N = 0 predicts nothing",
                    ));
                }
                if n > 1000 {
                    return Err(syn::Error::new_spanned(
                        e,
                        format!("horizon {n} is too long for a condensed QP (at most 1000)"),
                    ));
                }
                Ok(n)
            })
        })
}

/// The keywords of `terminal = …` and what each means.
const TERMINALS: [(Symbol, Terminal); 3] = [
    (symbol::RICCATI, Terminal::Riccati),
    (symbol::NONE, Terminal::None),
    (symbol::EQUALITY, Terminal::Equality),
];

/// `terminal = riccati | none | equality` or `p = [[…]]`, with the tokens written.
fn parse_terminal(cx: &Ctxt, args: &Args) -> (Terminal, Option<Expr>) {
    let p = matrix(cx, args, symbol::P, "P", false);
    let term_kw = spanned(cx, args, symbol::TERMINAL, |e| {
        let words = TERMINALS.map(|(s, _)| s.as_str());
        let id = attr::keyword(e, "terminal ingredient", &words)?;
        let kind = TERMINALS.iter().find(|(s, _)| id == *s).map(|(_, t)| t);
        kind.cloned()
            .ok_or_else(|| syn::Error::new_spanned(&id, "unknown terminal ingredient"))
    });
    match (p, term_kw) {
        (Some(p), None) => (Terminal::Given(p.value), Some(p.expr)),
        (Some(p), Some(t)) => {
            cx.error_spanned_by(
                &t.expr,
                "give either `terminal = …` or the terminal weight `p = [[…]]`, not both",
            );
            (Terminal::Given(p.value), Some(p.expr))
        }
        (None, Some(t)) => (t.value, Some(t.expr)),
        (None, None) => (Terminal::Riccati, None),
    }
}

/// `max_iterations` (1 ≤ k < 2³²) and `max_condition` (≥ 1, default 1e10).
fn parse_limits(cx: &Ctxt, args: &Args) -> (Option<u32>, f64) {
    let max_iterations = spanned(cx, args, symbol::MAX_ITERATIONS, |e| {
        let n = attr::usize_lit(e, "the iteration limit")?;
        if n == 0 || n > u32::MAX as usize {
            return Err(syn::Error::new_spanned(
                e,
                "the iteration limit must be between 1 and 2^32 − 1",
            ));
        }
        Ok(n as u32)
    })
    .map(|s| s.value);
    let max_condition = spanned(cx, args, symbol::MAX_CONDITION, |e| {
        let v = attr::number(e)?;
        if v < 1.0 {
            return Err(syn::Error::new_spanned(
                e,
                "a condition number is at least 1",
            ));
        }
        Ok(v)
    })
    .map_or(1e10, |s| s.value);
    (max_iterations, max_condition)
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn run(ts: proc_macro2::TokenStream) -> Result<MpcDecl, Vec<String>> {
        let args = Args::parse(ts).map_err(|e| vec![e.to_string()])?;
        let cx = Ctxt::new();
        let d = parse(&args, &cx, Span::call_site(), false);
        match cx.check() {
            Ok(()) => Ok(d.unwrap()),
            Err(e) => Err(e.into_iter().map(|e| e.to_string()).collect()),
        }
    }

    #[test]
    fn parses_the_issue_example() {
        let d = run(quote!(
            a = [[1.0, 0.1], [0.0, 1.0]],
            b = [[0.005], [0.1]],
            q = diag(1.0, 0.5),
            r = [[0.1]],
            horizon = 20,
            u_min = [-1.0],
            u_max = [1.0],
            terminal = riccati,
        ))
        .unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(d.horizon.value, 20);
        assert_eq!(d.terminal, Terminal::Riccati);
        assert!(matches!(d.model, DeclModel::Discrete { .. }));
    }

    #[test]
    fn collects_every_error() {
        let e = run(quote!(
            a = [[1.0]],
            b = [[1.0]],
            q = [[1.0]],
            horizn = 3,
            r = [[1.0]],
            tracking = 1
        ))
        .err()
        .unwrap();
        assert!(
            e.iter().any(|m| m.contains("did you mean `horizon`?")),
            "{e:?}"
        );
        assert!(
            e.iter().any(|m| m.contains("missing argument `horizon")),
            "{e:?}"
        );
        assert!(e.iter().any(|m| m.contains("`true` or `false`")), "{e:?}");
        let e = run(quote!(
            a = [[1.0]],
            b = [[1.0]],
            q = [[1.0]],
            r = [[1.0]],
            horizon = 0
        ))
        .err()
        .unwrap();
        assert!(e[0].contains("at least 1"), "{e:?}");
    }
}
