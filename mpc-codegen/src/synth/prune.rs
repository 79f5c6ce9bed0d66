//! Stage 3 for `x0_min`/`x0_max`: the rows of W z ≤ v (2.118) that no state x(0) in the declared
//! box can make active, proved here at compile time by the runtime's own proof
//! ([`mpc_runtime::controller::prune::row_margin`]: the row implied by the simple bounds on U
//! (2.119) for every x(0) of the box, with a margin), so a step whose state lies in the box
//! leaves them out. The proof and its margins go to the report.

use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::MpcDecl;
use mpc_runtime::controller::prune::{Row, row_margin};
use mpc_runtime::qp::NO_BOUND;

/// Writes the declared box (in the controller's coordinates) and the proof of each row into
/// the synthesised data ([`prove`]).
pub fn apply(decl: &MpcDecl, s: &mut crate::synth::mpc::MpcSynth) {
    let corner = |c: &Option<crate::parse::mpc::Spanned<Vec<f64>>>| {
        c.as_ref().map(|c| c.value.clone()).unwrap_or_default()
    };
    (s.x0_lo, s.x0_hi) = (corner(&decl.x0_min), corner(&decl.x0_max));
    s.pruned = prove(decl, (&s.w, &s.v_p, &s.v0), (&s.lb, &s.ub), (s.nz, s.np));
}

/// `x0_min` and `x0_max` both or neither, one finite entry per state each, `x0_min ≤ x0_max`;
/// every error spanned on the user's list. `false` on an error.
pub fn check_box(cx: &Ctxt, decl: &MpcDecl, n: usize) -> bool {
    let (lo, hi) = match (&decl.x0_min, &decl.x0_max) {
        (None, None) => return true,
        (Some(l), Some(h)) => (l, h),
        (Some(s), None) | (None, Some(s)) => {
            cx.error_spanned_by(
                &s.expr,
                "the box of states x(0) needs both corners: give `x0_min = [...]` and `x0_max = [...]`",
            );
            return false;
        }
    };
    let mut ok = true;
    for (s, what) in [(lo, "x0_min"), (hi, "x0_max")] {
        if s.value.len() != n {
            cx.error_spanned_by(
                &s.expr,
                format!(
                    "`{what}` has {} entries, but there are {n} states: give one per state",
                    s.value.len()
                ),
            );
            ok = false;
        } else if let Some(i) = s
            .value
            .iter()
            .position(|v| v.is_nan() || v.abs() >= NO_BOUND)
        {
            cx.error_spanned_by(
                &s.expr,
                format!(
                    "`{what}[{i}]` = {} is not a finite number: the box of states x(0) must be bounded (leave both keys out for no pruning)",
                    s.value[i]
                ),
            );
            ok = false;
        }
    }
    if ok && let Some(i) = (0..n).find(|&i| lo.value[i] > hi.value[i]) {
        cx.error_spanned_by(
            &lo.expr,
            format!(
                "`x0_min[{i}]` = {} is above `x0_max[{i}]` = {}: the box of states is empty",
                lo.value[i], hi.value[i]
            ),
        );
        ok = false;
    }
    ok
}

/// The proof for each row: its margin when the row is implied by the simple bounds for every
/// x(0) in the box (then pruned), `None` when it is kept (no box, no simple bounds, a row on a
/// reference, a disturbance or the previous input, or a bound the box can reach).
pub fn prove(
    decl: &MpcDecl,
    (w, v_p, v0): (&[f64], &[f64], &[f64]),
    (lb, ub): (&[f64], &[f64]),
    (nz, np): (usize, usize),
) -> Vec<Option<f64>> {
    let (Some(lo), Some(hi)) = (&decl.x0_min, &decl.x0_max) else {
        return vec![None; v0.len()];
    };
    (0..v0.len())
        .map(|i| {
            let row = Row {
                w: &w[i * nz..(i + 1) * nz],
                v_p: &v_p[i * np..(i + 1) * np],
                v0: v0[i],
            };
            row_margin(row, lb, ub, &lo.value, &hi.value)
        })
        .collect()
}
