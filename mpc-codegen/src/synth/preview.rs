//! Reference preview (issue 15.2): a reference r_k for every predicted state x(k), k = 1..N.
//!
//! The stage cost of a tracking controller is (x_k − x_r)ᵀQ(x_k − x_r) with one x_r over the
//! horizon (and P at k = N). With r_k per stage the cost changes by
//! Σ_k −2 (r_k − x_r)ᵀQ_k x_k + const, and x_k = S_x,k x̃(0) + S_u,k z (the prediction the QP
//! decides on, closed loop with prestabilisation), so only the linear term moves:
//!
//! ```text
//! ΔF = F_R (R − 1⊗x_r),   F_R = [−2 S_u,1ᵀQ_1, …, −2 S_u,Nᵀ Q_N]   (nz × N·n)
//! ```
//!
//! Q_k = Q for k < N, Q_N the terminal weight P (0 without one; the seed's indexing (2.127)
//! weights x(1..N−1) only). H, the rows W z ≤ v (on x, not on x − r) and the factor L⁻¹ are
//! unchanged, so a preview costs one nz × N·n product per step and no new factorisation.
//! The input reference u_r stays one value over the horizon.

use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{MpcDecl, Terminal};
use nalgebra::DMatrix;

/// `preview = true` with the terminal equality is refused: x(N) = x_r holds the one reference
/// of the QP's equality rows, which a preview does not move. `None` after an error.
pub fn check(cx: &Ctxt, decl: &MpcDecl) -> Option<()> {
    let Some(e) = &decl.preview else {
        return Some(());
    };
    if decl.terminal == Terminal::Equality {
        cx.error_spanned_by(
            e,
            "`preview = true` moves the reference of every stage through the cost, but `terminal = equality` \
             holds x(N) = x_r, one reference, as an equality of the QP; use `terminal = riccati` or `terminal = none` \
             with a preview",
        );
        return None;
    }
    Some(())
}

/// F_R (nz × N·n, row-major) from the prediction `su` (N·na × nm, the x̃(1..N) rows of
/// [`mpc_runtime::condense::prediction`]) whose first n entries of x̃ are the plant's state,
/// the state weight `q` (n×n) and the terminal weight `p` (n×n, `None`: none). Slack rows
/// (nz > nm) are zero.
pub fn f_r(
    su: &DMatrix<f64>,
    (n, na, nh, nz): (usize, usize, usize, usize),
    q: &DMatrix<f64>,
    p: Option<&DMatrix<f64>>,
) -> Vec<f64> {
    let nm = su.ncols();
    let zero = DMatrix::<f64>::zeros(n, n);
    let mut f = DMatrix::<f64>::zeros(nz, nh * n);
    for k in 1..=nh {
        let qk = if k < nh { q } else { p.unwrap_or(&zero) };
        let suk = su.view(((k - 1) * na, 0), (n, nm));
        let blk = suk.transpose() * qk * -2.0;
        f.view_mut((0, (k - 1) * n), (nm, n)).copy_from(&blk);
    }
    let mut out = Vec::with_capacity(nz * nh * n);
    for i in 0..nz {
        out.extend(f.row(i).iter());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scalar x(k+1) = x + u, N = 2, Q = 1, P = 3: x1 = x0 + u0, x2 = x0 + u0 + u1, so the
    /// cost's linear term in U from −2 r1 x1 − 6 r2 x2 is [−2r1 − 6r2, −6r2].
    #[test]
    fn scalar_integrator() {
        let su = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 1.0, 1.0]);
        let q = DMatrix::from_element(1, 1, 1.0);
        let p = DMatrix::from_element(1, 1, 3.0);
        let f = f_r(&su, (1, 1, 2, 2), &q, Some(&p));
        assert_eq!(f, [-2.0, -6.0, 0.0, -6.0]);
        assert_eq!(
            f_r(&su, (1, 1, 2, 3), &q, None),
            [-2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        );
    }
}
