//! The names of an MPC's states, inputs and outputs: `state_names`, `input_names`,
//! `output_names` checked against the model's sizes, or the defaults `x1…`, `u1…`, `y1…` (the
//! states and inputs of a stacked `control_affine` model are named as it declares them).

use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{MpcDecl, Spanned};

/// Resolved names, one per state, input and output (y = Cx; empty without C).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Names {
    /// One per state.
    pub states: Vec<String>,
    /// One per input.
    pub inputs: Vec<String>,
    /// One per output.
    pub outputs: Vec<String>,
}

/// Checks the declared name lists against n states, m inputs and ny outputs; errors go to
/// `cx`, spanned on the list. Returns whether they are usable.
pub fn check(cx: &Ctxt, decl: &MpcDecl, n: usize, m: usize, ny: usize) -> bool {
    let mut ok = true;
    let mut one = |list: &Option<Spanned<Vec<String>>>, key: &str, count: usize, what: &str| {
        if let Some(l) = list
            && l.value.len() != count
        {
            let msg = if count == 0 {
                format!(
                    "`{key}` names outputs, but the controller has none: outputs y = Cx need `c = [[…]]`"
                )
            } else {
                format!(
                    "`{key}` has {} name(s), but the model has {count} {what}: give one name per {what_one}",
                    l.value.len(),
                    what_one = what.trim_end_matches('s'),
                )
            };
            cx.error_spanned_by(&l.expr, msg);
            ok = false;
        }
    };
    one(&decl.names.states, "state_names", n, "states");
    one(&decl.names.inputs, "input_names", m, "inputs");
    one(&decl.names.outputs, "output_names", ny, "outputs");
    ok
}

/// The declared names, or `defaults` (states, inputs) when given and of the right length, or
/// `x1…`, `u1…`, `y1…`.
pub fn resolve(
    decl: &MpcDecl,
    (n, m, ny): (usize, usize, usize),
    defaults: Option<(&[String], &[String])>,
) -> Names {
    let pick =
        |list: &Option<Spanned<Vec<String>>>, d: Option<&[String]>, len: usize, p: &str| match (
            list, d,
        ) {
            (Some(l), _) if l.value.len() == len => l.value.clone(),
            (_, Some(d)) if d.len() == len => d.to_vec(),
            _ => (1..=len).map(|i| format!("{p}{i}")).collect(),
        };
    Names {
        states: pick(&decl.names.states, defaults.map(|d| d.0), n, "x"),
        inputs: pick(&decl.names.inputs, defaults.map(|d| d.1), m, "u"),
        outputs: pick(&decl.names.outputs, None, ny, "y"),
    }
}

/// One declared bound, in absolute values (`None`: no bound on that side).
#[derive(Clone, Debug, PartialEq)]
pub struct BoundRow {
    /// `u`, `Δu`, `x` or `y`.
    pub kind: &'static str,
    /// The bounded quantity's name.
    pub name: String,
    /// Lower bound.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
}

/// The declared input, rate, state and output bounds, one row per bounded entry, in absolute
/// values: `decl` is in deviations from `op` = (x*, u*) when there is one.
pub fn bound_rows(decl: &MpcDecl, names: &Names, op: Option<(&[f64], &[f64])>) -> Vec<BoundRow> {
    let none = mpc_runtime::qp::NO_BOUND;
    let mut rows = Vec::new();
    let mut add = |kind: &'static str,
                   lo: &Option<Spanned<Vec<f64>>>,
                   hi: &Option<Spanned<Vec<f64>>>,
                   names: &[String],
                   off: Option<&[f64]>| {
        for (i, name) in names.iter().enumerate() {
            let get = |v: &Option<Spanned<Vec<f64>>>| {
                v.as_ref()
                    .and_then(|s| s.value.get(i).copied())
                    .filter(|b| b.abs() < none)
                    .map(|b| b + off.and_then(|o| o.get(i)).copied().unwrap_or(0.0))
            };
            let (min, max) = (get(lo), get(hi));
            if min.is_some() || max.is_some() {
                rows.push(BoundRow {
                    kind,
                    name: name.clone(),
                    min,
                    max,
                });
            }
        }
    };
    let (x_op, u_op) = (op.map(|o| o.0), op.map(|o| o.1));
    add("u", &decl.u_min, &decl.u_max, &names.inputs, u_op);
    add("Δu", &decl.du_min, &decl.du_max, &names.inputs, None);
    add("x", &decl.x_min, &decl.x_max, &names.states, x_op);
    let y_op = match (&decl.c, x_op) {
        (Some(c), Some(x)) => Some(super::discretize::c_times(&c.value, x)),
        _ => None,
    };
    add(
        "y",
        &decl.y_min,
        &decl.y_max,
        &names.outputs,
        y_op.as_deref(),
    );
    rows
}
