//! Stage 2–3 glue for `#[linear_mpc]`: the model as the QP synthesis takes it. A continuous
//! model is discretised by zero-order hold ([`mpc_runtime::zoh`]); a model linearised at an
//! operating point (x*, u*) has its declaration shifted into deviations from it.

use crate::emit::mpc::ModelSource;
use crate::parse::attr::Matrix;
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{DeclModel, MpcDecl, Spanned};
use crate::synth::mpc::{self as smpc, ModelSpans};

/// The error for a continuous model without a usable sample time.
const NEEDS_TS: &str =
    "`linear_mpc` on a continuous model needs its sample time: add `sample_time = …` (seconds)";

/// The sample time of a continuous model: the attribute's `sample_time` when the model comes
/// from another macro and the attribute has one, else the model's own; an error (spanned on
/// the attribute) when there is none or it is not a positive number.
pub fn sample_time(cx: &Ctxt, decl: &MpcDecl, model_ts: Option<f64>) -> Option<f64> {
    let ts = match &decl.model {
        DeclModel::External { ts: Some(t) } => Some(t.value),
        _ => model_ts,
    };
    match ts {
        Some(t) if t.is_finite() && t > 0.0 => Some(t),
        _ => {
            cx.error_at(decl.span, NEEDS_TS);
            None
        }
    }
}

/// Discretises a model source (A, B of (2.112)); errors spanned on the user's tokens.
pub fn discretize(
    cx: &Ctxt,
    decl: &MpcDecl,
    source: &ModelSource,
    spans: &ModelSpans<'_>,
) -> Option<(Matrix, Matrix)> {
    match source {
        ModelSource::Discrete { a, b } => Some((a.clone(), b.clone())),
        ModelSource::Continuous { a_c, b_c, ts } => {
            zoh(cx, decl, a_c, b_c, sample_time(cx, decl, Some(*ts))?, spans)
        }
        ModelSource::ContinuousAt { a_c, b_c, ts, .. } => {
            zoh(cx, decl, a_c, b_c, sample_time(cx, decl, *ts)?, spans)
        }
        ModelSource::Linearized { params, .. } => {
            let msg = "`linear_mpc` on a model with struct-field parameters is not supported yet: give the parameters as numbers in the model so its Jacobians are constants";
            match params.first() {
                Some(p) => cx.error_spanned_by(p, msg),
                None => cx.error_at(decl.span, msg),
            }
            None
        }
    }
}

/// Zero-order hold of (A_c, B_c) at the (checked, positive) sample time `ts`.
fn zoh(
    cx: &Ctxt,
    decl: &MpcDecl,
    a_c: &Matrix,
    b_c: &Matrix,
    ts: f64,
    spans: &ModelSpans<'_>,
) -> Option<(Matrix, Matrix)> {
    let (n, m) = smpc::check_model(cx, decl.span, spans, a_c, b_c, ("A_c", "B_c"))?;
    let mut ad = vec![0.0; n * n];
    let mut bd = vec![0.0; n * m];
    let mut work = vec![0.0; mpc_runtime::zoh::zoh_work_len(n, m)];
    match mpc_runtime::zoh::zoh(&a_c.data, &b_c.data, n, m, ts, &mut ad, &mut bd, &mut work) {
        Ok(()) => Some((
            Matrix {
                rows: n,
                cols: n,
                data: ad,
            },
            Matrix {
                rows: n,
                cols: m,
                data: bd,
            },
        )),
        Err(e) => {
            let msg = smpc::zoh_diagnosis(a_c, b_c, ts, e);
            match smpc::ts_expr(decl) {
                Some(t) => cx.error_spanned_by(t, msg),
                None => cx.error_at(decl.span, msg),
            }
            None
        }
    }
}

/// The declaration in deviations from (x*, u*): bounds and references shifted.
pub fn shift_decl(decl: &MpcDecl, x_op: &[f64], u_op: &[f64]) -> MpcDecl {
    let mut d = decl.clone();
    let sub = |v: &mut Option<Spanned<Vec<f64>>>, by: &[f64]| {
        if let Some(s) = v
            && s.value.len() == by.len()
        {
            for (x, o) in s.value.iter_mut().zip(by) {
                if x.abs() < mpc_runtime::qp::NO_BOUND {
                    *x -= o;
                }
            }
        }
    };
    sub(&mut d.u_min, u_op);
    sub(&mut d.u_max, u_op);
    sub(&mut d.x_min, x_op);
    sub(&mut d.x_max, x_op);
    sub(&mut d.x0_min, x_op);
    sub(&mut d.x0_max, x_op);
    sub(&mut d.x_ref, x_op);
    sub(&mut d.u_ref, u_op);
    if let Some(c) = &decl.c {
        let y_op = c_times(&c.value, x_op);
        sub(&mut d.y_min, &y_op);
        sub(&mut d.y_max, &y_op);
        sub(&mut d.y_ref, &y_op);
    }
    d
}

/// C x for a row-major C (the output at the operating point).
pub fn c_times(c: &Matrix, x: &[f64]) -> Vec<f64> {
    (0..c.rows)
        .map(|i| (0..c.cols.min(x.len())).map(|j| c.at(i, j) * x[j]).sum())
        .collect()
}
