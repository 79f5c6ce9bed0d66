//! Shared by the MPC tests that hand a generated controller's QP to a reference solver: its parts
//! (`Tables::DATA`), an absent one as empty tables.
#![allow(dead_code)]

use mpc::__private::controller::{Bounds, Equality, Inequality, Tables};

/// The inequality rows, equality rows and simple bounds of `P`'s QP (absent: empty).
pub fn qp_parts<P: Tables<f64>>() -> (
    Inequality<'static, f64>,
    Equality<'static, f64>,
    Bounds<'static, f64>,
) {
    let d = P::DATA;
    (
        d.ineq.unwrap_or(Inequality {
            w: &[],
            wk_p: &[],
            wk0: &[],
            v_p: &[],
            v0: &[],
        }),
        d.eq.unwrap_or(Equality {
            g: &[],
            q_p: &[],
            q0: &[],
        }),
        d.bounds.unwrap_or(Bounds { lb: &[], ub: &[] }),
    )
}
