//! Stage 3 for `#[linear_mpc]`: from a checked declaration and a discrete model, the QP data the
//! controller solves at every step, all computed here at compile time in `f64` by the same
//! `mpc_runtime` functions a parametric controller would call at run time.
//!
//! The construction, in the order of the code:
//!
//! 1. The state is augmented with the constant signals the cost and the prediction depend on:
//!    x̃ = [x; x_r; u_r; e] (x_r, u_r with references, e = B d̂ with offset-free tracking), with
//!    x_r, u_r, e held constant and x(k+1) = Ax + Bu + e. The stage cost
//!    (x−x_r)ᵀQ(x−x_r) + (u−u_r)ᵀR(u−u_r) is then x̃ᵀQ̃x̃ + uᵀRu + 2x̃ᵀS̃u.
//! 2. With prestabilisation, u = −K̃x̃ + v (K̃ = [K, −K, −I, 0], K the LQR gain): the closed loop
//!    Ã − B̃K̃ is condensed, so H stays well conditioned for unstable plants.
//! 3. Condensing (2.128)–(2.136) on the augmented model ([`mpc_runtime::condense`]): H and
//!    F_p, with p = [x̃(0); u(−1)] the parameter vector of [`mpc_runtime::controller`].
//! 4. Constraint rows: input bounds (2.115) as simple bounds (2.119) (rows with
//!    prestabilisation), state/output bounds and rate bounds as rows W z ≤ v (2.118), the
//!    terminal equality as G z = q (2.117); soft bounds get one slack per channel with an exact
//!    (linear) penalty.
//! 5. The solver's fixed data: L⁻¹ with H = LLᵀ, K_p = −H⁻¹F_p, and cond(H), refused above the
//!    declared limit.

use crate::parse::attr::Matrix;
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{DeclModel, MpcDecl, Spanned, Terminal};
use mpc_runtime::condense::{self, Indexing};
use mpc_runtime::controller::limits::{LimitKind, LimitLayout};
use mpc_runtime::qp::NO_BOUND;
use mpc_runtime::riccati;
use nalgebra::DMatrix;
use quote::ToTokens;

/// Everything the emitter writes out: sizes, the model, the displayed matrices (2.131)–(2.136),
/// and the data of [`mpc_runtime::controller::MpcData`]. Matrices are row-major.
#[derive(Clone, Debug, Default)]
pub struct MpcSynth {
    /// States n.
    pub n: usize,
    /// Inputs m.
    pub m: usize,
    /// Outputs (rows of C), 0 without C.
    pub ny: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Decision variables: N·m plus slacks.
    pub nz: usize,
    /// Slack variables.
    pub ns: usize,
    /// Parameter vector length.
    pub np: usize,
    /// Inequality rows.
    pub m_in: usize,
    /// Equality rows.
    pub m_eq: usize,
    /// Simple bounds present.
    pub bounds: bool,
    /// Indexing of A_BAR, B_BAR.
    pub indexing: Option<Indexing>,
    /// Discrete A (n×n).
    pub a: Vec<f64>,
    /// Discrete B (n×m).
    pub b: Vec<f64>,
    /// C (ny×n), empty without outputs.
    pub c: Vec<f64>,
    /// Ā of (2.132) for the plain model in the declared indexing.
    pub a_bar: Vec<f64>,
    /// B̄ of (2.132).
    pub b_bar: Vec<f64>,
    /// The QP Hessian (nz×nz).
    pub h: Vec<f64>,
    /// Inverse Cholesky factor of H.
    pub linv: Vec<f64>,
    /// F = F_p p + f0.
    pub f_p: Vec<f64>,
    /// Constant part of F.
    pub f0: Vec<f64>,
    /// z_unc = K_p p + k0.
    pub k_p: Vec<f64>,
    /// Constant part of z_unc.
    pub k0: Vec<f64>,
    /// W (m_in×nz).
    pub w: Vec<f64>,
    /// W K_p (m_in×np).
    pub wk_p: Vec<f64>,
    /// W k0 (m_in).
    pub wk0: Vec<f64>,
    /// v_p (m_in×np).
    pub v_p: Vec<f64>,
    /// v0.
    pub v0: Vec<f64>,
    /// G (m_eq×nz).
    pub g: Vec<f64>,
    /// q_p (m_eq×np).
    pub q_p: Vec<f64>,
    /// q0.
    pub q0: Vec<f64>,
    /// Lower simple bounds (nz), empty without.
    pub lb: Vec<f64>,
    /// Upper simple bounds.
    pub ub: Vec<f64>,
    /// U = T_z z + T_p p (empty: identity).
    pub t_z: Vec<f64>,
    /// T_p.
    pub t_p: Vec<f64>,
    /// Input bounds (±1e30 = none).
    pub u_min: Vec<f64>,
    /// Upper input bounds.
    pub u_max: Vec<f64>,
    /// Rate bounds (empty without).
    pub du_min: Vec<f64>,
    /// Upper rate bounds.
    pub du_max: Vec<f64>,
    /// The limits vector b = [u_max; u_min; x_max; x_min; y_max; y_min; du_max; du_min] in
    /// the controller's coordinates ([`mpc_runtime::controller::limits`]).
    pub limits: Vec<f64>,
    /// Its blocks.
    pub limit_layout: LimitLayout,
    /// For each row of W z ≤ v, the entry of `limits` its v0 is (v0 = ±b_i).
    pub row_source: Vec<usize>,
    /// Observer gain (m×n), empty without offset-free tracking.
    pub l_obs: Vec<f64>,
    /// Target map ((n+m)×(m+ny)), empty without output tracking.
    pub m_target: Vec<f64>,
    /// Offsets of x_r, u_r, e, u(−1) in p.
    pub layout: [Option<usize>; 4],
    /// Terminal weight used.
    pub p_term: Vec<f64>,
    /// LQR gain K (m×n), when computed.
    pub k_lqr: Vec<f64>,
    /// cond(H) (2-norm).
    pub cond_h: f64,
    /// Initial references.
    pub x_ref0: Vec<f64>,
    /// Initial input reference.
    pub u_ref0: Vec<f64>,
    /// Initial output reference.
    pub y_ref0: Vec<f64>,
    /// Whether the initial reference is an output reference.
    pub output_tracking0: bool,
    /// QP iteration limit.
    pub max_iterations: Option<u32>,
    /// Prestabilised.
    pub prestabilized: bool,
    /// Offset-free tracking.
    pub offset_free: bool,
    /// Reference preview F_R (nz × N·n, [`super::preview`]), empty without `preview = true`.
    pub f_r: Vec<f64>,
    /// The steady-state Kalman filter ([`super::kalman`]), with `observer = kalman`.
    pub kalman: Option<super::kalman::KalmanSynth>,
    /// The names of the states, inputs and outputs ([`super::names`]).
    pub names: super::names::Names,
    /// The declared box of states x(0) (`x0_min`, `x0_max`, in the controller's coordinates),
    /// empty without.
    pub x0_lo: Vec<f64>,
    /// Its upper corner.
    pub x0_hi: Vec<f64>,
    /// Per row of W z ≤ v: the margin of its proof when it is pruned for the box
    /// ([`super::prune`]), `None` when it is kept.
    pub pruned: Vec<Option<f64>>,
}

impl MpcSynth {
    /// Whether some row is pruned for the declared box.
    pub fn prunes(&self) -> bool {
        self.pruned.iter().any(Option::is_some)
    }
}

fn dm(m: &Matrix) -> DMatrix<f64> {
    DMatrix::from_row_slice(m.rows, m.cols, &m.data)
}

fn rows_of(m: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

fn eig_range(m: &DMatrix<f64>) -> (f64, f64) {
    let e = m.clone().symmetric_eigen().eigenvalues;
    let lo = e.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = e.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

fn is_symmetric(m: &DMatrix<f64>) -> bool {
    let s = m.amax().max(1e-300);
    (m - m.transpose()).amax() <= 1e-12 * s
}

/// Where an error about the model lands: the user's matrix, or the attribute.
pub struct ModelSpans<'a> {
    /// Tokens of A (or A_c), if the user wrote them here.
    pub a: Option<&'a dyn ToTokens>,
    /// Tokens of B (or B_c).
    pub b: Option<&'a dyn ToTokens>,
}

fn err_at(cx: &Ctxt, at: Option<&dyn ToTokens>, span: proc_macro2::Span, msg: String) {
    match at {
        Some(t) => cx.error_spanned_by(t.to_token_stream(), msg),
        None => cx.error_at(span, msg),
    }
}

/// Checks the shapes of A and B (before ZOH or condensing). Returns (n, m) when usable.
pub fn check_model(
    cx: &Ctxt,
    decl_span: proc_macro2::Span,
    spans: &ModelSpans<'_>,
    a: &Matrix,
    b: &Matrix,
    names: (&str, &str),
) -> Option<(usize, usize)> {
    let (an, bn) = names;
    let mut ok = true;
    if a.rows == 0 || a.rows != a.cols {
        err_at(
            cx,
            spans.a,
            decl_span,
            format!(
                "{an} must be square (n×n for n states), but it is {}×{}",
                a.rows, a.cols
            ),
        );
        ok = false;
    }
    if b.rows != a.rows {
        err_at(
            cx,
            spans.b,
            decl_span,
            format!(
                "{bn} has {} rows but {an} has {}: {bn} needs one row per state (n×m)",
                b.rows, a.rows
            ),
        );
        ok = false;
    } else if b.cols == 0 {
        err_at(
            cx,
            spans.b,
            decl_span,
            format!("{bn} needs at least one column (input)"),
        );
        ok = false;
    }
    ok.then_some((a.rows, b.cols))
}

fn check_len(cx: &Ctxt, v: &Option<Spanned<Vec<f64>>>, len: usize, what: &str, per: &str) {
    if let Some(s) = v
        && s.value.len() != len
    {
        cx.error_spanned_by(
            &s.expr,
            format!(
                "{what} has {} {}, but there {} {len} {per}: give one bound per entry (±1e30 for none)",
                s.value.len(),
                if s.value.len() == 1 { "entry" } else { "entries" },
                if len == 1 { "is" } else { "are" }
            ),
        );
    }
}

fn vec_or(v: &Option<Spanned<Vec<f64>>>, len: usize, default: f64) -> Vec<f64> {
    v.as_ref()
        .map(|s| s.value.clone())
        .filter(|x| x.len() == len)
        .unwrap_or_else(|| vec![default; len])
}

fn bounded(b: f64) -> bool {
    b.is_finite() && b.abs() < NO_BOUND
}

fn check_order(
    cx: &Ctxt,
    lo: &Option<Spanned<Vec<f64>>>,
    hi: &Option<Spanned<Vec<f64>>>,
    what: (&str, &str),
) {
    if let (Some(l), Some(h)) = (lo, hi) {
        for (i, (a, b)) in l.value.iter().zip(&h.value).enumerate() {
            if a > b {
                cx.error_spanned_by(
                    &l.expr,
                    format!(
                        "`{}[{i}]` = {a} is above `{}[{i}]` = {b}: no input sequence can satisfy these bounds",
                        what.0, what.1
                    ),
                );
            }
        }
    }
}

/// Checks the declaration's weights, bounds and options against the model's sizes (n states,
/// m inputs), every error spanned on the user's tokens. Returns Q, R, C and the output count.
#[allow(clippy::type_complexity)]
pub fn check_declaration(
    cx: &Ctxt,
    decl: &MpcDecl,
    n: usize,
    m: usize,
) -> Option<(DMatrix<f64>, DMatrix<f64>, Option<DMatrix<f64>>, usize)> {
    let q = dm(&decl.q.value);
    let mut bad = !check_q(cx, decl, &q, n);
    let r = dm(&decl.r.value);
    bad |= !check_r(cx, decl, &r, m);
    let c = decl.c.as_ref().map(|s| dm(&s.value));
    let ny = c.as_ref().map_or(0, |c| c.nrows());
    bad |= !check_lengths(cx, decl, c.as_ref(), n, m);
    bad |= !super::prune::check_box(cx, decl, n);
    check_bound_pairs(cx, decl);
    bad |= !check_tracking(cx, decl, c.is_some(), ny, m);
    bad |= !super::names::check(cx, decl, n, m, ny);
    if bad || cx.has_errors() {
        return None;
    }
    Some((q, r, c, ny))
}

/// Q: n×n, symmetric, positive semidefinite.
fn check_q(cx: &Ctxt, decl: &MpcDecl, q: &DMatrix<f64>, n: usize) -> bool {
    if q.nrows() != n || q.ncols() != n {
        cx.error_spanned_by(
            &decl.q.expr,
            format!(
                "Q must be {n}×{n} (one row and column per state), but it is {}×{}",
                q.nrows(),
                q.ncols()
            ),
        );
        return false;
    } else if !is_symmetric(q) {
        cx.error_spanned_by(&decl.q.expr, "Q must be symmetric");
        return false;
    }
    let (lo, hi) = eig_range(q);
    if lo < -1e-12 * hi.abs().max(1.0) {
        cx.error_spanned_by(
            &decl.q.expr,
            format!("Q must be positive semidefinite, but it has the eigenvalue {lo:.3e}"),
        );
        return false;
    }
    true
}

/// R: m×m, symmetric, positive definite.
fn check_r(cx: &Ctxt, decl: &MpcDecl, r: &DMatrix<f64>, m: usize) -> bool {
    if r.nrows() != m || r.ncols() != m {
        cx.error_spanned_by(
            &decl.r.expr,
            format!(
                "R must be {m}×{m} (one row and column per input), but it is {}×{}",
                r.nrows(),
                r.ncols()
            ),
        );
        return false;
    } else if !is_symmetric(r) {
        cx.error_spanned_by(&decl.r.expr, "R must be symmetric");
        return false;
    }
    let (lo, hi) = eig_range(r);
    if lo <= 1e-12 * hi.abs().max(1e-300) || lo <= 0.0 {
        cx.error_spanned_by(
            &decl.r.expr,
            format!(
                "R must be positive definite (the QP Hessian H = 2(B̄ᵀQ̄B̄ + R̄) needs it), but its smallest eigenvalue is {lo:.3e}"
            ),
        );
        return false;
    }
    true
}

/// C's columns, and one entry per input, state or output in every bound and reference.
fn check_lengths(cx: &Ctxt, decl: &MpcDecl, c: Option<&DMatrix<f64>>, n: usize, m: usize) -> bool {
    let mut ok = true;
    let ny = c.map_or(0, |c| c.nrows());
    if let (Some(cm), Some(cs)) = (c, &decl.c)
        && cm.ncols() != n
    {
        cx.error_spanned_by(
            &cs.expr,
            format!(
                "C must have one column per state ({n}), but it has {}",
                cm.ncols()
            ),
        );
        ok = false;
    }
    check_len(cx, &decl.u_min, m, "`u_min`", "inputs");
    check_len(cx, &decl.u_max, m, "`u_max`", "inputs");
    check_len(cx, &decl.du_min, m, "`du_min`", "inputs");
    check_len(cx, &decl.du_max, m, "`du_max`", "inputs");
    check_len(cx, &decl.x_min, n, "`x_min`", "states");
    check_len(cx, &decl.x_max, n, "`x_max`", "states");
    check_len(cx, &decl.x_ref, n, "`x_ref`", "states");
    check_len(cx, &decl.u_ref, m, "`u_ref`", "inputs");
    for (v, name) in [
        (&decl.y_min, "`y_min`"),
        (&decl.y_max, "`y_max`"),
        (&decl.y_ref, "`y_ref`"),
    ] {
        if let Some(s) = v {
            if c.is_none() {
                cx.error_spanned_by(
                    &s.expr,
                    format!("{name} needs the output matrix `c = [[…]]` (y = Cx)"),
                );
                ok = false;
            } else {
                check_len(cx, v, ny, name, "outputs (rows of C)");
            }
        }
    }
    ok
}

/// Lower bounds below upper bounds; rate bounds on both sides, around 0.
fn check_bound_pairs(cx: &Ctxt, decl: &MpcDecl) {
    check_order(cx, &decl.u_min, &decl.u_max, ("u_min", "u_max"));
    check_order(cx, &decl.x_min, &decl.x_max, ("x_min", "x_max"));
    check_order(cx, &decl.y_min, &decl.y_max, ("y_min", "y_max"));
    check_order(cx, &decl.du_min, &decl.du_max, ("du_min", "du_max"));
    if let Some(s) = &decl.du_min
        && s.value.iter().any(|v| *v > 0.0)
    {
        cx.error_spanned_by(
            &s.expr,
            "`du_min` must be ≤ 0, or holding the input constant is infeasible",
        );
    }
    if let Some(s) = &decl.du_max
        && s.value.iter().any(|v| *v < 0.0)
    {
        cx.error_spanned_by(
            &s.expr,
            "`du_max` must be ≥ 0, or holding the input constant is infeasible",
        );
    }
    if decl.du_min.is_some() != decl.du_max.is_some() {
        let s = decl
            .du_min
            .as_ref()
            .or(decl.du_max.as_ref())
            .map(|s| &s.expr);
        if let Some(e) = s {
            cx.error_spanned_by(
                e,
                "give both `du_min` and `du_max` (use ±1e30 for a side without bound)",
            );
        }
    }
}

/// Offset-free and output tracking need as many outputs as inputs; soft constraints need
/// state or output bounds.
fn check_tracking(cx: &Ctxt, decl: &MpcDecl, has_c: bool, ny: usize, m: usize) -> bool {
    let mut ok = true;
    if let Some(of) = &decl.offset_free {
        if !has_c {
            cx.error_spanned_by(
                of,
                "offset-free tracking needs the tracked outputs: give `c = [[…]]` with one row per input and `y_ref = […]`",
            );
            ok = false;
        } else if ny != m {
            cx.error_spanned_by(
                of,
                format!("offset-free tracking needs as many tracked outputs as inputs, but C has {ny} rows and there are {m} inputs"),
            );
            ok = false;
        }
    }
    if let Some(yr) = &decl.y_ref
        && has_c
        && ny != m
    {
        cx.error_spanned_by(
            &yr.expr,
            format!(
                "an output reference needs as many outputs as inputs to define the steady state (C has {ny} rows, {m} inputs); give `x_ref`/`u_ref` instead"
            ),
        );
        ok = false;
    }
    let has_state_bounds = decl.x_min.is_some()
        || decl.x_max.is_some()
        || decl.y_min.is_some()
        || decl.y_max.is_some();
    if let Some(s) = &decl.soft
        && !has_state_bounds
    {
        cx.error_spanned_by(&s.expr, "soft constraints soften state or output bounds, but none is declared (`x_min`, `x_max`, `y_min`, `y_max`)");
        ok = false;
    }
    ok
}

/// The declared sample time's tokens (continuous or stacked model), if written.
pub fn ts_expr(decl: &MpcDecl) -> Option<&syn::Expr> {
    match &decl.model {
        DeclModel::Continuous { ts, .. } => Some(&ts.expr),
        DeclModel::External { ts: Some(ts) } => Some(&ts.expr),
        _ => None,
    }
}

/// Where a badly scaled discrete model is blamed: the sample time that made it, else A.
fn scale_span<'a>(decl: &'a MpcDecl, spans: &ModelSpans<'a>) -> Option<&'a dyn ToTokens> {
    match ts_expr(decl) {
        Some(e) => Some(e),
        None => spans.a,
    }
}

/// A number as a user would write it: `1e10`, `1e-300`, `0.05`.
fn num(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e4).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v:?}")
    }
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// Why the Riccati equation (A, B, Q, R) failed when the model is too badly scaled for `f64`:
/// entries so large that AᵀPA, P ~ ρ(A)²·R overflow, or a model that barely moves in one sample
/// (A = I to working precision, BᵀPB and BR⁻¹Bᵀ below resolution). `None` when the scaling is
/// ordinary (then the pair itself is not stabilisable or (A, Q) not detectable).
pub fn scale_diagnosis(decl: &MpcDecl, a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<String> {
    let n = a.nrows();
    let (amax, bmax) = (max_abs(a), max_abs(b));
    let dmax = max_abs(&(a - DMatrix::<f64>::identity(n, n)));
    let rho = a
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let ts = match &decl.model {
        DeclModel::Continuous { ts, .. } => Some(ts.value),
        DeclModel::External { ts: Some(ts) } => Some(ts.value),
        _ => None,
    };
    if amax > 1e15 || bmax > 1e15 || rho > 1e15 {
        let hint = match ts {
            Some(t) => format!(
                "`sample_time = {}` is too long for this model: use a shorter one (or rescale the model)",
                num(t)
            ),
            None => {
                "rescale the model (state and input units) so its entries are moderate".to_string()
            }
        };
        return Some(format!(
            "the discrete model is too badly scaled for the Riccati equation: A has entries up to {amax:.1e} \
             (spectral radius {rho:.1e}) and B up to {bmax:.1e}, so its products (AᵀPA, with P growing like \
             ρ(A)²·R) overflow or lose every digit in f64; {hint}"
        ));
    }
    if bmax < 1e-100 || (dmax < 1e-12 && bmax < 1e-12) {
        let hint = match ts {
            Some(t) => format!(
                "`sample_time = {}` is too short for this model: use one comparable to its time constants",
                num(t)
            ),
            None => "rescale the model (state and input units)".to_string(),
        };
        return Some(format!(
            "the discrete model barely moves in one sample: A differs from I by at most {dmax:.1e} and B has \
             entries of at most {bmax:.1e}, so BR⁻¹Bᵀ and BᵀPB fall below what f64 resolves and (A, B) is \
             numerically not stabilisable; {hint}"
        ));
    }
    None
}

/// Why the zero-order hold of (A_c, B_c) over `ts` failed, for a message: e^(A_c·ts) overflows
/// when an eigenvalue's real part α has α·ts > ln(f64::MAX) ≈ 709.8.
pub fn zoh_diagnosis(a_c: &Matrix, b_c: &Matrix, ts: f64, e: mpc_runtime::zoh::ZohError) -> String {
    let finite = a_c.data.iter().chain(&b_c.data).all(|v| v.is_finite());
    if e != mpc_runtime::zoh::ZohError::NonFinite || !finite {
        return format!("zero-order hold failed: {e}");
    }
    let alpha = dm(a_c)
        .complex_eigenvalues()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let ln_max = f64::MAX.ln();
    if alpha * ts > ln_max {
        format!(
            "the zero-order hold overflows: A_c has an eigenvalue with real part {}, so over one sample \
             (`sample_time = {}`) the state grows by e^{}, beyond the largest f64 (≈ e^709.8); use a \
             sample time below {} s (a few times shorter for a usable prediction)",
            num(alpha),
            num(ts),
            num(alpha * ts),
            num((ln_max / alpha * 1e3).floor() / 1e3)
        )
    } else {
        let norm = (0..a_c.cols)
            .map(|j| (0..a_c.rows).map(|i| a_c.at(i, j).abs()).sum::<f64>())
            .fold(0.0, f64::max);
        format!(
            "the zero-order hold overflowed computing e^(A_c·ts): ‖A_c‖₁·ts = {:.3e} with `sample_time = {}` \
             (the exponential and the input integral exceed the largest f64); use a shorter sample time or \
             rescale the model",
            norm * ts,
            num(ts)
        )
    }
}

/// The terminal equality x(N) = x_r (2.117) keeps the QP feasible from one step to the next only if
/// x_r can be held: some constant u with x_r = A x_r + B u. A declared `x_ref` that is not such an
/// equilibrium is refused (output references give equilibrium targets and are not checked here).
fn check_terminal_reference(
    cx: &Ctxt,
    decl: &MpcDecl,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Option<()> {
    let Some(xr) = &decl.x_ref else {
        return Some(());
    };
    if decl.terminal != Terminal::Equality
        || decl.y_ref.is_some()
        || decl.offset_free.is_some()
        || xr.value.len() != a.nrows()
    {
        return Some(());
    }
    let n = a.nrows();
    let x = nalgebra::DVector::from_column_slice(&xr.value);
    let need = (DMatrix::<f64>::identity(n, n) - a) * &x;
    let scale = max_abs(b).max(1e-300);
    let u = b
        .clone()
        .svd(true, true)
        .solve(&need, 1e-12 * scale)
        .unwrap_or_else(|_| nalgebra::DVector::zeros(b.ncols()));
    let left = &need - b * &u;
    let size = max_abs(a).max(1.0) * x.amax().max(1.0);
    if left.amax() <= 1e-9 * size {
        return Some(());
    }
    let list = |v: &nalgebra::DVector<f64>| {
        let items: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
        format!("[{}]", items.join(", "))
    };
    cx.error_spanned_by(
        &xr.expr,
        format!(
            "`terminal = equality` needs x_r to be an equilibrium of x(k+1) = Ax(k) + Bu(k) (2.117), but no \
             constant input holds this `x_ref`: the least-squares input {} leaves x_r − (A x_r + B u) = {}, so \
             x(N) = x_r cannot be kept and the QP turns infeasible; give an `x_ref` with (I − A)x_r in the range \
             of B, an output reference `y_ref` (its targets are equilibria), or `terminal = riccati`",
            list(&u),
            list(&left)
        ),
    );
    None
}

/// The terminal ingredient (P, and the indexing it implies) and the LQR gain K when the Riccati
/// terminal weight or prestabilisation needs it. Errors go to `cx`.
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn terminal_and_gain(
    cx: &Ctxt,
    decl: &MpcDecl,
    spans: &ModelSpans<'_>,
    (a_m, b_m): (&Matrix, &Matrix),
    (a, b): (&DMatrix<f64>, &DMatrix<f64>),
    (q, r): (&DMatrix<f64>, &DMatrix<f64>),
) -> Option<(Option<DMatrix<f64>>, Option<DMatrix<f64>>, Indexing)> {
    let (n, m) = (a.nrows(), b.ncols());
    // Terminal weight and LQR gain.
    let need_lqr = decl.terminal == Terminal::Riccati || decl.prestabilize.is_some();
    let (mut p_riccati, mut k_lqr) = (None, None);
    if need_lqr {
        let mut pv = vec![0.0; n * n];
        let mut kv = vec![0.0; m * n];
        let mut work = vec![0.0; riccati::dare_work_len(n, m)];
        let qv = rows_of(q);
        let rv = rows_of(r);
        match riccati::dare(
            &a_m.data, &b_m.data, &qv, &rv, n, m, &mut pv, &mut kv, &mut work,
        ) {
            Ok(()) => {
                p_riccati = Some(DMatrix::from_row_slice(n, n, &pv));
                k_lqr = Some(DMatrix::from_row_slice(m, n, &kv));
            }
            Err(e) => {
                if let Some(msg) = scale_diagnosis(decl, a, b) {
                    err_at(cx, scale_span(decl, spans), decl.span, msg);
                    return None;
                }
                let msg = format!(
                    "the discrete Riccati equation has no stabilising solution ({e}); give `p = [[…]]` or `terminal = none`"
                );
                match (&decl.prestabilize, &decl.terminal_expr) {
                    (Some(ps), _) => cx.error_spanned_by(ps, msg),
                    (None, Some(t)) => cx.error_spanned_by(t, msg),
                    (None, None) => cx.error_at(decl.span, msg),
                }
                return None;
            }
        }
    }
    let (p_term, indexing) = match &decl.terminal {
        Terminal::Riccati => (p_riccati.clone(), Indexing::Terminal),
        Terminal::None => (None, Indexing::Seed),
        Terminal::Equality => (None, Indexing::Terminal),
        Terminal::Given(pm) => {
            let p = dm(pm);
            let e = decl.terminal_expr.as_ref();
            if p.nrows() != n || p.ncols() != n {
                if let Some(e) = e {
                    cx.error_spanned_by(
                        e,
                        format!("P must be {n}×{n}, but it is {}×{}", p.nrows(), p.ncols()),
                    );
                }
                return None;
            }
            let (lo, hi) = eig_range(&p);
            if !is_symmetric(&p) || lo < -1e-12 * hi.abs().max(1.0) {
                if let Some(e) = e {
                    cx.error_spanned_by(e, format!("P must be symmetric positive semidefinite (smallest eigenvalue {lo:.3e})"));
                }
                return None;
            }
            (Some(p), Indexing::Terminal)
        }
    };
    Some((p_term, k_lqr, indexing))
}

/// Synthesises the QP data. `a`, `b` are the discrete model (2.112). Errors go to `cx`
/// spanned on the declaration's tokens; `None` when nothing can be emitted.
pub fn synthesize(
    cx: &Ctxt,
    decl: &MpcDecl,
    a_m: &Matrix,
    b_m: &Matrix,
    spans: &ModelSpans<'_>,
) -> Option<MpcSynth> {
    let (n, m) = check_model(cx, decl.span, spans, a_m, b_m, ("A", "B"))?;
    if a_m.data.iter().chain(&b_m.data).any(|v| !v.is_finite()) {
        err_at(
            cx,
            spans.a,
            decl.span,
            "the model has a non-finite entry".into(),
        );
        return None;
    }
    let nh = decl.horizon.value;
    let a = dm(a_m);
    let b = dm(b_m);
    let (q, r, c, ny) = check_declaration(cx, decl, n, m)?;
    let kalman = match &decl.kalman {
        Some(k) => Some(super::kalman::synthesize(
            cx,
            decl,
            k,
            (&a, &b),
            c.as_ref(),
        )?),
        None => None,
    };
    check_terminal_reference(cx, decl, &a, &b)?;
    if scale_diagnosis(decl, &a, &b).is_none() {
        super::modes::check(cx, decl, spans.a, (&a, &b, &q))?;
    }
    super::preview::check(cx, decl)?;
    let (p_term, k_lqr, indexing) =
        terminal_and_gain(cx, decl, spans, (a_m, b_m), (&a, &b), (&q, &r))?;
    // 1.–2. Augmented model, prestabilised.
    let aug = augment(decl, (&a, &b), (&q, &r), p_term.as_ref());
    let cl = prestabilise(decl, &aug, k_lqr.as_ref(), &r);
    // 3. Condensing.
    let cd = condensed(cx, decl, &aug, &cl, &r)?;
    // 4. Constraints.
    let cs = constraints(decl, &aug, &cl, &cd, c.as_ref(), ny, indexing);
    let eq = terminal_equality(decl, &aug, &cd, cs.nz, cs.rate);
    // 5. The QP.
    let qp = qp_data(cx, decl, &a, &aug, &cl, &cd, &cs)?;
    // Offset-free observer and steady-state targets.
    // With the Kalman filter, d̂ is its estimate: the runtime's own disturbance observer is off.
    let l_obs = if kalman.is_some() {
        Vec::new()
    } else {
        observer(cx, decl, &b)?
    };
    let m_target = targets(cx, decl, (&a, &b), c.as_ref(), ny)?;
    // Displayed matrices of the plain model (2.131)–(2.132).
    let (mut sx0, mut su0) = (vec![0.0; nh * n * n], vec![0.0; nh * n * nh * m]);
    let _ = condense::prediction(&a_m.data, &b_m.data, n, m, nh, &mut sx0, &mut su0);
    let (mut a_bar, mut b_bar) = (vec![0.0; nh * n * n], vec![0.0; nh * n * nh * m]);
    let _ = condense::condensed_ab(&sx0, &su0, n, m, nh, indexing, &mut a_bar, &mut b_bar);
    let (tracking, offset_free) = (aug.tracking, aug.offset_free);
    let layout = [
        tracking.then_some(aug.ox_r),
        tracking.then_some(aug.ou_r),
        offset_free.then_some(aug.oe),
        cs.rate.then_some(aug.na),
    ];
    let (t_z, t_p) = input_map(&aug, &cl, &cd, &cs);
    Some(MpcSynth {
        n,
        m,
        ny,
        horizon: nh,
        nz: cs.nz,
        ns: cs.ns,
        np: cs.np,
        m_in: cs.m_in,
        m_eq: eq.m_eq,
        bounds: cs.bounds,
        indexing: Some(indexing),
        a: a_m.data.clone(),
        b: b_m.data.clone(),
        c: c.as_ref().map(rows_of).unwrap_or_default(),
        a_bar,
        b_bar,
        h: qp.h,
        linv: qp.linv,
        f_p: qp.f_p,
        f0: qp.f0,
        k_p: qp.k_p,
        k0: qp.k0,
        w: cs.w,
        wk_p: qp.wk_p,
        wk0: qp.wk0,
        v_p: cs.v_p,
        v0: cs.v0,
        g: eq.g,
        q_p: eq.q_p,
        q0: eq.q0,
        lb: cs.lb,
        ub: cs.ub,
        t_z,
        t_p,
        u_min: cs.u_min,
        u_max: cs.u_max,
        du_min: cs.du_min,
        du_max: cs.du_max,
        limits: cs.limits,
        limit_layout: cs.limit_layout,
        row_source: cs.row_source,
        l_obs,
        m_target,
        layout,
        p_term: p_term.as_ref().map(rows_of).unwrap_or_default(),
        k_lqr: k_lqr.as_ref().map(rows_of).unwrap_or_default(),
        cond_h: qp.cond_h,
        output_tracking0: decl.y_ref.is_some() || offset_free,
        x_ref0: vec_or(&decl.x_ref, n, 0.0),
        u_ref0: vec_or(&decl.u_ref, m, 0.0),
        y_ref0: vec_or(&decl.y_ref, ny, 0.0),
        max_iterations: decl.max_iterations,
        prestabilized: cl.prestab,
        offset_free,
        f_r: if decl.preview.is_some() {
            super::preview::f_r(&cd.sum, (n, aug.na, nh, cs.nz), &q, p_term.as_ref())
        } else {
            Vec::new()
        },
        kalman,
        names: super::names::resolve(decl, (n, m, ny), None),
        x0_lo: Vec::new(),
        x0_hi: Vec::new(),
        pruned: Vec::new(),
    })
    .map(|mut s| {
        super::prune::apply(decl, &mut s);
        s
    })
}

/// Step 1: the augmented model x̃ = [x; x_r; u_r; e] and its cost.
struct Augmented {
    n: usize,
    m: usize,
    nh: usize,
    /// Length of x̃.
    na: usize,
    /// Offsets of x_r, u_r, e in x̃.
    ox_r: usize,
    ou_r: usize,
    oe: usize,
    tracking: bool,
    offset_free: bool,
    at: DMatrix<f64>,
    bt: DMatrix<f64>,
    qt: DMatrix<f64>,
    st: DMatrix<f64>,
    pt: Option<DMatrix<f64>>,
}

fn augment(
    decl: &MpcDecl,
    (a, b): (&DMatrix<f64>, &DMatrix<f64>),
    (q, r): (&DMatrix<f64>, &DMatrix<f64>),
    p_term: Option<&DMatrix<f64>>,
) -> Augmented {
    let (n, m) = (a.nrows(), b.ncols());
    let tracking = decl.tracking
        || decl.x_ref.is_some()
        || decl.u_ref.is_some()
        || decl.y_ref.is_some()
        || decl.offset_free.is_some()
        || decl.preview.is_some();
    let offset_free = decl.offset_free.is_some();
    let (ox_r, ou_r) = (n, 2 * n);
    let oe = if tracking { 2 * n + m } else { n };
    let na = if tracking { 2 * n + m } else { n } + if offset_free { n } else { 0 };
    let mut at = DMatrix::<f64>::zeros(na, na);
    let mut bt = DMatrix::<f64>::zeros(na, m);
    let mut qt = DMatrix::<f64>::zeros(na, na);
    let mut st = DMatrix::<f64>::zeros(na, m);
    let mut pt = p_term.map(|_| DMatrix::<f64>::zeros(na, na));
    at.view_mut((0, 0), (n, n)).copy_from(a);
    bt.view_mut((0, 0), (n, m)).copy_from(b);
    qt.view_mut((0, 0), (n, n)).copy_from(q);
    if let (Some(pt), Some(p)) = (pt.as_mut(), p_term) {
        pt.view_mut((0, 0), (n, n)).copy_from(p);
    }
    if tracking {
        for i in 0..n + m {
            at[(n + i, n + i)] = 1.0;
        }
        qt.view_mut((0, ox_r), (n, n)).copy_from(&(-q));
        qt.view_mut((ox_r, 0), (n, n)).copy_from(&(-q));
        qt.view_mut((ox_r, ox_r), (n, n)).copy_from(q);
        qt.view_mut((ou_r, ou_r), (m, m)).copy_from(r);
        st.view_mut((ou_r, 0), (m, m)).copy_from(&(-r));
        if let (Some(pt), Some(p)) = (pt.as_mut(), p_term) {
            pt.view_mut((0, ox_r), (n, n)).copy_from(&(-p));
            pt.view_mut((ox_r, 0), (n, n)).copy_from(&(-p));
            pt.view_mut((ox_r, ox_r), (n, n)).copy_from(p);
        }
    }
    if offset_free {
        for i in 0..n {
            at[(i, oe + i)] = 1.0;
            at[(oe + i, oe + i)] = 1.0;
        }
    }
    Augmented {
        n,
        m,
        nh: decl.horizon.value,
        na,
        ox_r,
        ou_r,
        oe,
        tracking,
        offset_free,
        at,
        bt,
        qt,
        st,
        pt,
    }
}

/// Step 2: the closed loop of u = −K̃x̃ + v (K̃ = 0 without prestabilisation) and its cost.
struct Closed {
    prestab: bool,
    kt: DMatrix<f64>,
    acl: DMatrix<f64>,
    qcl: DMatrix<f64>,
    scl: DMatrix<f64>,
}

fn prestabilise(
    decl: &MpcDecl,
    aug: &Augmented,
    k_lqr: Option<&DMatrix<f64>>,
    r: &DMatrix<f64>,
) -> Closed {
    let (n, m, na) = (aug.n, aug.m, aug.na);
    let mut kt = DMatrix::<f64>::zeros(m, na);
    if decl.prestabilize.is_some() {
        let k = k_lqr.expect("LQR gain computed above");
        kt.view_mut((0, 0), (m, n)).copy_from(k);
        if aug.tracking {
            kt.view_mut((0, aug.ox_r), (m, n)).copy_from(&(-k));
            for i in 0..m {
                kt[(i, aug.ou_r + i)] = -1.0;
            }
        }
    }
    let prestab = decl.prestabilize.is_some();
    let (at, bt, qt, st) = (&aug.at, &aug.bt, &aug.qt, &aug.st);
    let acl = at - bt * &kt;
    let qcl = qt + kt.transpose() * r * &kt - st * &kt - kt.transpose() * st.transpose();
    let scl = st - kt.transpose() * r;
    let qcl = (&qcl + qcl.transpose()) * 0.5;
    Closed {
        prestab,
        kt,
        acl,
        qcl,
        scl,
    }
}

/// Step 3: the prediction (S_x, S_u) of the closed loop, the condensed cost (H in v, F in
/// x̃0) and the map U = T_z v + T_p x̃0.
struct Condensed {
    sx: Vec<f64>,
    su: Vec<f64>,
    hv: Vec<f64>,
    fv: Vec<f64>,
    sxm: DMatrix<f64>,
    sum: DMatrix<f64>,
    tz: DMatrix<f64>,
    tp: DMatrix<f64>,
}

fn condensed(
    cx: &Ctxt,
    decl: &MpcDecl,
    aug: &Augmented,
    cl: &Closed,
    r: &DMatrix<f64>,
) -> Option<Condensed> {
    let (m, nh, na) = (aug.m, aug.nh, aug.na);
    let (nn, nm) = (nh * na, nh * m);
    let (mut sx, mut su) = (vec![0.0; nn * na], vec![0.0; nn * nm]);
    let acl_v = rows_of(&cl.acl);
    let bt_v = rows_of(&aug.bt);
    if let Err(e) = condense::prediction(&acl_v, &bt_v, na, m, nh, &mut sx, &mut su) {
        cx.error_spanned_by(
            &decl.horizon.expr,
            format!("the prediction over this horizon overflows ({e}): the model is too unstable for N = {nh}; use `prestabilize = true` or a shorter horizon"),
        );
        return None;
    }
    let (mut hv, mut fv) = (vec![0.0; nm * nm], vec![0.0; nm * na]);
    let mut work = vec![0.0; condense::cost_work_len(na, m, nh)];
    let qcl_v = rows_of(&cl.qcl);
    let r_v = rows_of(r);
    let s_v = rows_of(&cl.scl);
    let p_v = aug.pt.as_ref().map(rows_of);
    let has_cross = aug.tracking || cl.prestab;
    if let Err(e) = condense::cost(
        &sx,
        &su,
        &qcl_v,
        &r_v,
        has_cross.then_some(&s_v[..]),
        p_v.as_deref(),
        na,
        m,
        nh,
        &mut hv,
        &mut fv,
        &mut work,
    ) {
        cx.error_spanned_by(&decl.horizon.expr, format!("condensing failed: {e}"));
        return None;
    }
    let sxm = DMatrix::from_row_slice(nn, na, &sx);
    let sum = DMatrix::from_row_slice(nn, nm, &su);
    // U = T_z v + T_p x̃0.
    let (tz, tp) = if cl.prestab {
        let kt = &cl.kt;
        let mut tz = DMatrix::<f64>::identity(nm, nm);
        let mut tp = DMatrix::<f64>::zeros(nm, na);
        tp.view_mut((0, 0), (m, na)).copy_from(&(-kt));
        for k in 1..nh {
            let sxk = sxm.view(((k - 1) * na, 0), (na, na));
            let suk = sum.view(((k - 1) * na, 0), (na, nm));
            tp.view_mut((k * m, 0), (m, na)).copy_from(&(-kt * sxk));
            let mut blk = tz.view((k * m, 0), (m, nm)).clone_owned();
            blk -= kt * suk;
            tz.view_mut((k * m, 0), (m, nm)).copy_from(&blk);
        }
        (tz, tp)
    } else {
        (DMatrix::identity(nm, nm), DMatrix::zeros(nm, na))
    };
    Some(Condensed {
        sx,
        su,
        hv,
        fv,
        sxm,
        sum,
        tz,
        tp,
    })
}

/// Constraint rows as they accumulate: (W in v, V in x̃0, V in u(−1), v0, soft channel).
struct Rows<'a> {
    w: Vec<Vec<f64>>,
    vp: Vec<Vec<f64>>,
    v0: Vec<f64>,
    /// The entry of the limits vector each row's v0 comes from.
    src: Vec<usize>,
    slack: Vec<Option<usize>>,
    prestab: bool,
    rate: bool,
    m: usize,
    tz: &'a DMatrix<f64>,
    tp: &'a DMatrix<f64>,
}

impl Rows<'_> {
    /// Rows W_U U ≤ v0 + V_x x̃0 + V_u u(−1) in U (`in_u`) are mapped through
    /// U = T_z v + T_p x̃0; rows from the prediction of the (closed-loop) model are already in v.
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        wu: &DMatrix<f64>,
        v0: &[f64],
        vx: &DMatrix<f64>,
        vu: Option<&DMatrix<f64>>,
        (slack, src): (&[Option<usize>], &[usize]),
        in_u: bool,
    ) {
        let (wz, vxz) = if in_u && self.prestab {
            (wu * self.tz, vx - wu * self.tp)
        } else {
            (wu.clone(), vx.clone())
        };
        for i in 0..wu.nrows() {
            self.w.push(wz.row(i).iter().cloned().collect());
            let mut vp: Vec<f64> = vxz.row(i).iter().cloned().collect();
            if self.rate {
                match vu {
                    Some(vu) => vp.extend(vu.row(i).iter().cloned()),
                    None => vp.extend(std::iter::repeat_n(0.0, self.m)),
                }
            }
            self.vp.push(vp);
            self.v0.push(v0[i]);
            self.src.push(src[i]);
            self.slack.push(slack[i]);
        }
    }
}

/// Step 4: the constraint data of the QP.
struct Constraints {
    rate: bool,
    np: usize,
    nz: usize,
    ns: usize,
    m_in: usize,
    bounds: bool,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    du_min: Vec<f64>,
    du_max: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    w: Vec<f64>,
    v_p: Vec<f64>,
    v0: Vec<f64>,
    limits: Vec<f64>,
    limit_layout: LimitLayout,
    row_source: Vec<usize>,
}

fn constraints(
    decl: &MpcDecl,
    aug: &Augmented,
    cl: &Closed,
    cd: &Condensed,
    c: Option<&DMatrix<f64>>,
    ny: usize,
    indexing: Indexing,
) -> Constraints {
    let (n, m, nh, na) = (aug.n, aug.m, aug.nh, aug.na);
    let nm = nh * m;
    let prestab = cl.prestab;
    let rate = decl.du_min.is_some() && decl.du_max.is_some();
    let np = na + if rate { m } else { 0 };
    let u_min = vec_or(&decl.u_min, m, -NO_BOUND);
    let u_max = vec_or(&decl.u_max, m, NO_BOUND);
    let mut rows = Rows {
        w: vec![],
        vp: vec![],
        v0: vec![],
        src: vec![],
        slack: vec![],
        prestab,
        rate,
        m,
        tz: &cd.tz,
        tp: &cd.tp,
    };
    let xb = decl.x_min.is_some() || decl.x_max.is_some();
    let yb = c.is_some() && (decl.y_min.is_some() || decl.y_max.is_some());
    let limit_layout = LimitLayout {
        nu: m,
        nx: if xb { n } else { 0 },
        ny: if yb { ny } else { 0 },
        nr: if rate { m } else { 0 },
    };
    let input_bounded = u_min.iter().chain(&u_max).any(|v| bounded(*v));
    if input_bounded && prestab {
        input_rows(&mut rows, &u_min, &u_max, nh, na);
    }
    // State and output bounds at k = 1..N (seed indexing: 1..N−1), soft channels numbered.
    let stages = if indexing == Indexing::Seed {
        nh - 1
    } else {
        nh
    };
    let mut ns = 0usize;
    let soft = decl.soft.is_some();
    if decl.x_min.is_some() || decl.x_max.is_some() {
        let lo = vec_or(&decl.x_min, n, -NO_BOUND);
        let hi = vec_or(&decl.x_max, n, NO_BOUND);
        let id = DMatrix::identity(n, n);
        let at = limit_layout.block(LimitKind::State).0;
        output_rows(
            &mut rows,
            (aug, cd),
            &id,
            (&lo, &hi, at),
            stages,
            soft,
            &mut ns,
        );
    }
    if let Some(cm) = c
        && (decl.y_min.is_some() || decl.y_max.is_some())
    {
        let lo = vec_or(&decl.y_min, ny, -NO_BOUND);
        let hi = vec_or(&decl.y_max, ny, NO_BOUND);
        let at = limit_layout.block(LimitKind::Output).0;
        output_rows(
            &mut rows,
            (aug, cd),
            cm,
            (&lo, &hi, at),
            stages,
            soft,
            &mut ns,
        );
    }
    let (du_min, du_max) = if rate {
        (
            vec_or(&decl.du_min, m, -NO_BOUND),
            vec_or(&decl.du_max, m, NO_BOUND),
        )
    } else {
        (vec![], vec![])
    };
    if rate {
        let at = limit_layout.block(LimitKind::Rate).0;
        rate_rows(&mut rows, (&du_min, &du_max, at), nh, na);
    }
    let nz = nm + ns;
    // Simple bounds on z: the inputs (without prestabilisation) and the slacks.
    let bounds = (input_bounded && !prestab) || ns > 0;
    let (mut lb, mut ub) = (Vec::new(), Vec::new());
    if bounds {
        for _ in 0..nh {
            for j in 0..m {
                lb.push(if prestab { -NO_BOUND } else { u_min[j] });
                ub.push(if prestab { NO_BOUND } else { u_max[j] });
            }
        }
        for _ in 0..ns {
            lb.push(0.0);
            ub.push(NO_BOUND);
        }
    }
    let m_in = rows.w.len();
    let mut w = Vec::with_capacity(m_in * nz);
    let mut v_p = Vec::with_capacity(m_in * np);
    for i in 0..m_in {
        w.extend(&rows.w[i]);
        for s in 0..ns {
            w.push(if rows.slack[i] == Some(s) { -1.0 } else { 0.0 });
        }
        v_p.extend(&rows.vp[i]);
    }
    let limits = limits_vector(decl, &limit_layout, (&u_min, &u_max), (&du_min, &du_max));
    debug_assert!(
        rows.src
            .iter()
            .zip(&rows.v0)
            .all(|(&i, v)| limit_layout.sign::<f64>(i) * limits[i] == *v),
        "every row's v0 is ± one entry of the limits vector"
    );
    Constraints {
        rate,
        np,
        nz,
        ns,
        m_in,
        bounds,
        u_min,
        u_max,
        du_min,
        du_max,
        lb,
        ub,
        w,
        v_p,
        v0: rows.v0,
        limits,
        limit_layout,
        row_source: rows.src,
    }
}

/// b = [u_max; u_min; x_max; x_min; y_max; y_min; du_max; du_min], the declared blocks only
/// (±1e30 for an entry without a bound).
fn limits_vector(
    decl: &MpcDecl,
    layout: &LimitLayout,
    (u_min, u_max): (&[f64], &[f64]),
    (du_min, du_max): (&[f64], &[f64]),
) -> Vec<f64> {
    let mut b = Vec::with_capacity(layout.len());
    b.extend(u_max);
    b.extend(u_min);
    if layout.nx > 0 {
        b.extend(vec_or(&decl.x_max, layout.nx, NO_BOUND));
        b.extend(vec_or(&decl.x_min, layout.nx, -NO_BOUND));
    }
    if layout.ny > 0 {
        b.extend(vec_or(&decl.y_max, layout.ny, NO_BOUND));
        b.extend(vec_or(&decl.y_min, layout.ny, -NO_BOUND));
    }
    b.extend(du_max);
    b.extend(du_min);
    b
}

/// u_min ≤ u(k) ≤ u_max as rows in U (with prestabilisation, where z is v, not U).
fn input_rows(rows: &mut Rows<'_>, u_min: &[f64], u_max: &[f64], nh: usize, na: usize) {
    let m = u_min.len();
    let nm = nh * m;
    let mut wu = Vec::new();
    let (mut v0, mut src) = (Vec::new(), Vec::new());
    for k in 0..nh {
        for j in 0..m {
            for (upper, bnd) in [(true, u_max[j]), (false, u_min[j])] {
                if bounded(bnd) {
                    let mut row = vec![0.0; nm];
                    row[k * m + j] = if upper { 1.0 } else { -1.0 };
                    wu.push(row);
                    v0.push(if upper { bnd } else { -bnd });
                    src.push(if upper { j } else { m + j });
                }
            }
        }
    }
    let wum = DMatrix::from_fn(wu.len(), nm, |i, j| wu[i][j]);
    let none = vec![None; wu.len()];
    let vx = DMatrix::zeros(wu.len(), na);
    rows.push(&wum, &v0, &vx, None, (&none, &src), true);
}

/// Bounds lo ≤ C x(k) ≤ hi over the stages, one slack per bounded channel when soft.
fn output_rows(
    rows: &mut Rows<'_>,
    (aug, cd): (&Augmented, &Condensed),
    cmat: &DMatrix<f64>,
    (lo, hi, at): (&[f64], &[f64], usize),
    stages: usize,
    soft: bool,
    ns: &mut usize,
) {
    let (n, m, nh, na) = (aug.n, aug.m, aug.nh, aug.na);
    let nm = nh * m;
    let ny = cmat.nrows();
    let mut ct = DMatrix::<f64>::zeros(ny, na);
    ct.view_mut((0, 0), (ny, n)).copy_from(cmat);
    let ct_v = rows_of(&ct);
    let count = condense::count_bound_rows(lo, hi, stages);
    if count == 0 {
        return;
    }
    let (mut w, mut v0, mut vx) = (
        vec![0.0; count * nm],
        vec![0.0; count],
        vec![0.0; count * na],
    );
    let got = condense::bound_rows(
        &cd.sx, &cd.su, &ct_v, None, lo, hi, ny, na, m, nh, 1, stages, &mut w, &mut v0, &mut vx,
    )
    .expect("sizes computed above");
    debug_assert_eq!(got, count);
    // Channel of each row, in the order bound_rows writes them; one slack per channel.
    let mut ids = vec![None; ny];
    if soft {
        for (i, id) in ids.iter_mut().enumerate() {
            if bounded(lo[i]) || bounded(hi[i]) {
                *id = Some(*ns);
                *ns += 1;
            }
        }
    }
    // ... and the entry of the limits vector (upper block at `at`, lower after it).
    let (mut chan, mut src) = (Vec::with_capacity(count), Vec::with_capacity(count));
    for _ in 0..stages {
        for i in 0..ny {
            for (bnd, entry) in [(hi[i], at + i), (lo[i], at + ny + i)] {
                if bounded(bnd) {
                    chan.push(ids[i]);
                    src.push(entry);
                }
            }
        }
    }
    let wm = DMatrix::from_row_slice(count, nm, &w);
    let vxm = DMatrix::from_row_slice(count, na, &vx);
    rows.push(&wm, &v0, &vxm, None, (&chan, &src), false);
}

/// Rate bounds du_min ≤ u(k) − u(k−1) ≤ du_max, u(−1) a parameter.
fn rate_rows(
    rows: &mut Rows<'_>,
    (du_min, du_max, at): (&[f64], &[f64], usize),
    nh: usize,
    na: usize,
) {
    let m = du_min.len();
    let nm = nh * m;
    let count = condense::count_rate_rows(du_min, du_max, nh);
    let (mut w, mut v0, mut vu) = (
        vec![0.0; count * nm],
        vec![0.0; count],
        vec![0.0; count * m],
    );
    condense::rate_rows(du_min, du_max, m, nh, &mut w, &mut v0, &mut vu)
        .expect("sizes computed above");
    // The entry of the limits vector of each row, in rate_rows' order.
    let mut src = Vec::with_capacity(count);
    for _ in 0..nh {
        for i in 0..m {
            for (bnd, entry) in [(du_max[i], at + i), (du_min[i], at + m + i)] {
                if bounded(bnd) {
                    src.push(entry);
                }
            }
        }
    }
    let wm = DMatrix::from_row_slice(count, nm, &w);
    let vum = DMatrix::from_row_slice(count, m, &vu);
    let vx = DMatrix::zeros(count, na);
    rows.push(&wm, &v0, &vx, Some(&vum), (&vec![None; count], &src), true);
}

/// The terminal equality x(N) = x_r (2.117) as G z = q_p p + q0.
struct Equality {
    g: Vec<f64>,
    q_p: Vec<f64>,
    q0: Vec<f64>,
    m_eq: usize,
}

fn terminal_equality(
    decl: &MpcDecl,
    aug: &Augmented,
    cd: &Condensed,
    nz: usize,
    rate: bool,
) -> Equality {
    let (n, m, nh, na) = (aug.n, aug.m, aug.nh, aug.na);
    let nm = nh * m;
    let (mut g, mut q_p, mut q0) = (Vec::new(), Vec::new(), Vec::new());
    let mut m_eq = 0;
    if decl.terminal == Terminal::Equality {
        let mut ceq = DMatrix::<f64>::zeros(n, na);
        ceq.view_mut((0, 0), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        if aug.tracking {
            ceq.view_mut((0, aug.ox_r), (n, n))
                .copy_from(&(-DMatrix::<f64>::identity(n, n)));
        }
        // The prediction (sxm, sum) is of the model the QP decides on: with prestabilisation
        // the closed loop Ã − B̃K̃ driven by v, so x(N) − x_r = ceq (Sx x̃0 + Su v) is already
        // in the decision variable (not in U = T_z v + T_p x̃0).
        let gz = &ceq * cd.sum.view(((nh - 1) * na, 0), (na, nm));
        let qxz = -(&ceq * cd.sxm.view(((nh - 1) * na, 0), (na, na)));
        for i in 0..n {
            let mut row: Vec<f64> = gz.row(i).iter().cloned().collect();
            row.extend(std::iter::repeat_n(0.0, nz - nm));
            g.extend(row);
            let mut qr: Vec<f64> = qxz.row(i).iter().cloned().collect();
            if rate {
                qr.extend(std::iter::repeat_n(0.0, m));
            }
            q_p.extend(qr);
            q0.push(0.0);
        }
        m_eq = n;
    }
    Equality { g, q_p, q0, m_eq }
}

/// Step 5: the QP's fixed data.
struct QpData {
    h: Vec<f64>,
    f_p: Vec<f64>,
    f0: Vec<f64>,
    linv: Vec<f64>,
    k_p: Vec<f64>,
    k0: Vec<f64>,
    wk_p: Vec<f64>,
    wk0: Vec<f64>,
    cond_h: f64,
}

/// H, F_p, f0, the factor, the unconstrained map K_p, k0, and cond(H) (refused above
/// `max_condition`).
fn qp_data(
    cx: &Ctxt,
    decl: &MpcDecl,
    a: &DMatrix<f64>,
    aug: &Augmented,
    cl: &Closed,
    cd: &Condensed,
    cs: &Constraints,
) -> Option<QpData> {
    let (nh, na, nm) = (aug.nh, aug.na, aug.nh * aug.m);
    let (nz, ns, np) = (cs.nz, cs.ns, cs.np);
    let mut h = DMatrix::<f64>::zeros(nz, nz);
    h.view_mut((0, 0), (nm, nm))
        .copy_from(&DMatrix::from_row_slice(nm, nm, &cd.hv));
    let (rho, wq) = decl.soft.as_ref().map(|s| s.value).unwrap_or((0.0, 1.0));
    for s in 0..ns {
        h[(nm + s, nm + s)] = 2.0 * wq;
    }
    let h = (&h + h.transpose()) * 0.5;
    let mut f_p = DMatrix::<f64>::zeros(nz, np);
    f_p.view_mut((0, 0), (nm, na))
        .copy_from(&DMatrix::from_row_slice(nm, na, &cd.fv));
    let mut f0 = vec![0.0; nz];
    for s in 0..ns {
        f0[nm + s] = rho;
    }
    let (lo, hi) = eig_range(&h);
    let cond_h = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    if cond_h.is_nan() || cond_h > decl.max_condition {
        ill_conditioned(cx, decl, a, cl.prestab, nh, cond_h);
        return None;
    }
    let h_v = rows_of(&h);
    let mut linv = vec![0.0; nz * nz];
    if let Err(e) = mpc_runtime::qp::dense::inverse_factor(&h_v, nz, &mut linv) {
        cx.error_spanned_by(
            &decl.r.expr,
            format!("the QP Hessian H cannot be factored: {e}"),
        );
        return None;
    }
    // K_p = −H⁻¹F_p, k0 = −H⁻¹f0 and their rows' maps W K_p, W k0: the runtime's routine, the
    // one parametric controllers call.
    let f_p = rows_of(&f_p);
    let (mut k_p, mut wk_p) = (vec![0.0; nz * np], vec![0.0; cs.m_in * np]);
    let (mut k0, mut wk0) = (vec![0.0; nz], vec![0.0; cs.m_in]);
    let mut scratch = vec![0.0; nz * np.max(1)];
    let maps = [(&f_p, np, &mut k_p, &mut wk_p), (&f0, 1, &mut k0, &mut wk0)];
    for (f, c, k, wk) in maps {
        let w = Some((&cs.w[..], cs.m_in, &mut wk[..]));
        if let Err(e) = condense::unconstrained_map(&linv, f, nz, c, w, k, &mut scratch) {
            cx.error_spanned_by(
                &decl.r.expr,
                format!("the unconstrained optimum of the QP cannot be computed: {e}"),
            );
            return None;
        }
    }
    Some(QpData {
        h: h_v,
        f_p,
        f0,
        linv,
        k_p,
        k0,
        wk_p,
        wk0,
        cond_h,
    })
}

/// The error for cond(H) above `max_condition`, on the horizon.
fn ill_conditioned(
    cx: &Ctxt,
    decl: &MpcDecl,
    a: &DMatrix<f64>,
    prestab: bool,
    nh: usize,
    cond_h: f64,
) {
    let rho_a = a
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let hint = if prestab {
        "reduce the horizon or rescale the model".to_string()
    } else {
        format!(
            "the open loop has spectral radius {rho_a:.4} so A^N dominates the prediction; use `prestabilize = true` (u = −Kx + v, K the LQR gain) or a shorter horizon"
        )
    };
    cx.error_spanned_by(
        &decl.horizon.expr,
        format!(
            "the condensed QP is too ill-conditioned at horizon {nh}: cond(H) = {} exceeds {:.1e} (`max_condition`); {hint}",
            if cond_h.is_finite() { format!("{cond_h:.3e}") } else { "∞ (H is numerically singular)".to_string() },
            decl.max_condition
        ),
    );
}

/// The offset-free observer's gain L (m×n), empty without `offset_free`.
fn observer(cx: &Ctxt, decl: &MpcDecl, b: &DMatrix<f64>) -> Option<Vec<f64>> {
    let Some(of) = &decl.offset_free else {
        return Some(Vec::new());
    };
    let (n, m) = (b.nrows(), b.ncols());
    // Kalman gain for d(k+1) = d(k), ν = B d + noise (dual Riccati with A = I, C = B).
    let bt_m = b.transpose();
    let rvn = (b.norm_squared() / m as f64).max(1e-300);
    let (mut pd, mut kd) = (vec![0.0; m * m], vec![0.0; n * m]);
    let mut work = vec![0.0; riccati::dare_work_len(m, n)];
    let eye_m = rows_of(&DMatrix::<f64>::identity(m, m));
    let rv = rows_of(&(DMatrix::<f64>::identity(n, n) * rvn));
    if riccati::dare(
        &eye_m,
        &rows_of(&bt_m),
        &eye_m,
        &rv,
        m,
        n,
        &mut pd,
        &mut kd,
        &mut work,
    )
    .is_err()
    {
        cx.error_spanned_by(of, "the disturbance observer cannot be designed: B has a zero column, so that input's disturbance is not observable");
        return None;
    }
    let kdm = DMatrix::from_row_slice(n, m, &kd);
    Some(rows_of(&kdm.transpose()))
}

/// The steady-state target map ((n+m)×(m+ny)), empty without output tracking.
fn targets(
    cx: &Ctxt,
    decl: &MpcDecl,
    (a, b): (&DMatrix<f64>, &DMatrix<f64>),
    c: Option<&DMatrix<f64>>,
    ny: usize,
) -> Option<Vec<f64>> {
    let (n, m) = (a.nrows(), b.ncols());
    let Some(cm) = c else {
        return Some(Vec::new());
    };
    if !(ny == m && (decl.y_ref.is_some() || decl.offset_free.is_some())) {
        return Some(Vec::new());
    }
    let mut lhs = DMatrix::<f64>::zeros(n + m, n + m);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&(DMatrix::identity(n, n) - a));
    lhs.view_mut((0, n), (n, m)).copy_from(&(-b));
    lhs.view_mut((n, 0), (m, n)).copy_from(cm);
    let mut rhs = DMatrix::<f64>::zeros(n + m, m + ny);
    rhs.view_mut((0, 0), (n, m)).copy_from(b);
    rhs.view_mut((n, m), (ny, ny))
        .copy_from(&DMatrix::identity(ny, ny));
    let lu = lhs.clone().full_piv_lu();
    let sv = lhs.clone().singular_values();
    let smin = sv.iter().cloned().fold(f64::INFINITY, f64::min);
    let smax = sv.iter().cloned().fold(0.0, f64::max);
    match lu.solve(&rhs) {
        Some(mt) if smin > 1e-10 * smax => Some(rows_of(&mt)),
        _ => {
            cx.error_spanned_by(
                &decl.c.as_ref().unwrap().expr,
                "the steady-state target system [[I − A, −B], [C, 0]] is singular: these outputs cannot be held at an arbitrary reference by a constant input (e.g. the plant has a zero at z = 1)",
            );
            None
        }
    }
}

/// T_z, T_p of U = T_z z + T_p p, row-major over z and p (empty without prestabilisation).
fn input_map(
    aug: &Augmented,
    cl: &Closed,
    cd: &Condensed,
    cs: &Constraints,
) -> (Vec<f64>, Vec<f64>) {
    let (m, nm) = (aug.m, aug.nh * aug.m);
    let mut tz_z = Vec::new();
    let mut tp_p = Vec::new();
    if cl.prestab {
        for i in 0..nm {
            tz_z.extend(cd.tz.row(i).iter().cloned());
            tz_z.extend(std::iter::repeat_n(0.0, cs.nz - nm));
            tp_p.extend(cd.tp.row(i).iter().cloned());
            if cs.rate {
                tp_p.extend(std::iter::repeat_n(0.0, m));
            }
        }
    }
    (tz_z, tp_p)
}
