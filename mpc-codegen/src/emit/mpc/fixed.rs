//! The fixed-size unconstrained path (`controller::fixed`): its tables (K_x and the screened
//! rows D_x by columns, the certified ball's scaling) and the step's fast path that uses them.

use super::plan::Plan;
use super::{arr, usz};
use crate::synth::mpc::MpcSynth;
use proc_macro2::TokenStream;
use quote::quote;

/// The rows of the fixed path (`controller::fixed`): D = V_p − W K_p (m_in×np) and the rows
/// screened, each with its opposite row when there is one (D of that row is exactly −D of
/// the first, as for the two sides of a bound).
pub struct FixedRows {
    pub d: Vec<f64>,
    pub row: Vec<usize>,
    pub pair: Vec<Option<usize>>,
}

impl FixedRows {
    pub fn new(s: &MpcSynth) -> Self {
        let (np, n) = (s.np, s.n);
        let d: Vec<f64> = s.v_p.iter().zip(&s.wk_p).map(|(v, w)| v - w).collect();
        let key = |i: usize, sign: f64| -> Vec<u64> {
            (0..n)
                .map(|j| {
                    let v = sign * d[i * np + j];
                    // +0 and −0 are one key.
                    if v == 0.0 { 0 } else { v.to_bits() }
                })
                .collect()
        };
        let mut open: std::collections::HashMap<Vec<u64>, Vec<usize>> = Default::default();
        let (mut row, mut pair) = (Vec::new(), Vec::new());
        let mut slot = vec![usize::MAX; s.m_in];
        for i in 0..s.m_in {
            // A row whose negation is waiting becomes its partner.
            if let Some(k) = open.get_mut(&key(i, -1.0)).and_then(|v| v.pop()) {
                pair[slot[k]] = Some(i);
                continue;
            }
            slot[i] = row.len();
            row.push(i);
            pair.push(None);
            open.entry(key(i, 1.0)).or_default().push(i);
        }
        FixedRows { d, row, pair }
    }
}

/// The certified ball of the fixed path: the scaling w_j = max |entry| of column j over the
/// bounded entries of z (rows ∓K_x) and the screened rows of D_x, and each one's
/// 1/‖· W⁻¹‖ (INV_FREE: does not depend on x(0), or not bounded).
struct Ball {
    w: Vec<f64>,
    inv_norm: Vec<f64>,
    inv_norm_z: Vec<f64>,
}

fn ball(s: &MpcSynth, fx: &FixedRows, lb: &[f64], ub: &[f64]) -> Ball {
    let n = s.n;
    let no_bound = mpc_runtime::qp::NO_BOUND;
    let bounded: Vec<usize> = (0..s.nz)
        .filter(|&i| lb[i] > -no_bound || ub[i] < no_bound)
        .collect();
    let kx = |i: usize, j: usize| s.k_p[i * s.np + j];
    let dx = |i: usize, j: usize| fx.d[i * s.np + j];
    let w: Vec<f64> = (0..n)
        .map(|j| {
            let k = bounded.iter().map(|&i| kx(i, j).abs());
            let d = fx.row.iter().map(|&i| dx(i, j).abs());
            k.chain(d).fold(0.0, f64::max)
        })
        .collect();
    let inv_free = mpc_runtime::controller::fixed::INV_FREE;
    let inv_scaled = |row: &dyn Fn(usize) -> f64| {
        let nrm = (0..n)
            .filter(|&j| w[j] > 0.0)
            .map(|j| (row(j) / w[j]).powi(2))
            .sum::<f64>()
            .sqrt();
        if nrm > 0.0 { 1.0 / nrm } else { inv_free }
    };
    let inv_norm: Vec<f64> = fx.row.iter().map(|&i| inv_scaled(&|j| dx(i, j))).collect();
    let inv_norm_z: Vec<f64> = (0..s.nz)
        .map(|i| {
            if bounded.contains(&i) {
                inv_scaled(&|j| kx(i, j))
            } else {
                inv_free
            }
        })
        .collect();
    Ball {
        w,
        inv_norm,
        inv_norm_z,
    }
}

/// `impl Fixed<ty, …> for Plant`: the fixed path's tables, cast when `f32`.
fn fixed_impl(p: &Plan<'_>, ty: TokenStream, f32: bool) -> TokenStream {
    let (name, nx_l, nz_l, mip_l) = (p.name, &p.l.nx, &p.l.nz, &p.l.mip);
    let (cols_cast, cast) = if f32 {
        (
            quote!(__mpc::controller::fixed::cast_cols_f32),
            quote!(__mpc::controller::cast_f32),
        )
    } else {
        (TokenStream::new(), TokenStream::new())
    };
    // Without screened rows the row tables are empty (and not emitted).
    let (d_x, inv_norm, row, pair) = if p.fixed_rows.row.is_empty() {
        (quote!(&[[]; #nx_l]), quote!(&[]), quote!(&[]), quote!(&[]))
    } else {
        (
            quote!(&#cols_cast(&#name::__MPC_D_X)),
            quote!(&#cast(&#name::__MPC_INV_NORM_X)),
            quote!(&#name::__MPC_ROW_X),
            quote!(&#name::__MPC_PAIR_X),
        )
    };
    quote! {
        impl __mpc::controller::fixed::Fixed<#ty, #nx_l, #nz_l, #mip_l> for #name {
            const FIXED: __mpc::controller::fixed::FixedTables<'static, #ty, #nx_l, #nz_l, #mip_l> =
                __mpc::controller::fixed::FixedTables {
                    k_x: &#cols_cast(&#name::__MPC_K_X),
                    d_x: #d_x,
                    inv_norm: #inv_norm,
                    inv_norm_z: &#cast(&#name::__MPC_INV_NORM_Z_X),
                    ball_w: &#cast(&#name::__MPC_BALL_W_X),
                    row: #row,
                    pair: #pair,
                };
        }
    }
}

/// The fixed path's tables (public consts) and their `Fixed<f64>`/`Fixed<f32>` impls (for the
/// private block), when it applies.
pub fn tables(p: &Plan<'_>) -> Option<(TokenStream, TokenStream)> {
    if !p.fixed {
        return None;
    }
    let (s, fx, name) = (p.s, &p.fixed_rows, p.name);
    let (n, np) = (s.n, s.np);
    let cols = |t: &[f64], rows: usize, j: usize| -> Vec<f64> {
        (0..rows).map(|i| t[i * np + j]).collect()
    };
    let k_cols = (0..n).map(|j| arr(&cols(&s.k_p, s.nz, j)));
    let d_cols = (0..n).map(|j| {
        let col: Vec<f64> = fx.row.iter().map(|&i| fx.d[i * np + j]).collect();
        arr(&col)
    });
    let no_bound = mpc_runtime::qp::NO_BOUND;
    let (lb, ub) = if s.bounds {
        (s.lb.clone(), s.ub.clone())
    } else {
        (vec![-no_bound; s.nz], vec![no_bound; s.nz])
    };
    let b = ball(s, fx, &lb, &ub);
    let (inv_norm, inv_norm_z, ball_w) = (arr(&b.inv_norm), arr(&b.inv_norm_z), arr(&b.w));
    let rows = fx.row.iter().map(|&i| usz(i));
    let pairs = fx.pair.iter().map(|p| match p {
        Some(j) => {
            let j = usz(*j);
            quote!(#j)
        }
        None => quote!(::mpc::__private::controller::fixed::NO_PAIR),
    });
    let (f64_impl, f32_impl) = (
        fixed_impl(p, quote!(f64), false),
        fixed_impl(p, quote!(f32), true),
    );
    let (nx_l, nz_l, mip_l) = (&p.l.nx, &p.l.nz, &p.l.mip);
    let row_tables = (!fx.row.is_empty()).then(|| {
        quote! {
            /// D_x = (V_p − W K_p) restricted to x(0), by columns, one row per pair of
            /// opposite rows: the slacks of the rows (2.118) at the unconstrained optimum are
            /// D_x x(0) + s_off.
            #[doc(hidden)]
            pub const __MPC_D_X: [[f64; #mip_l]; #nx_l] = [#(#d_cols),*];
            /// 1/‖D_x,i W⁻¹‖ (INV_FREE for rows independent of x(0)).
            #[doc(hidden)]
            pub const __MPC_INV_NORM_X: [f64; #mip_l] = #inv_norm;
            /// The row of W z ≤ v each row of D_x is.
            #[doc(hidden)]
            pub const __MPC_ROW_X: [usize; #mip_l] = [#(#rows),*];
            /// Its opposite row (D negated), or none.
            #[doc(hidden)]
            pub const __MPC_PAIR_X: [usize; #mip_l] = [#(#pairs),*];
        }
    });
    let consts = quote! {
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            /// K_x by columns (`controller::fixed`): entry [j][i] is the gain of x(0)_j in
            /// z_unc,i of (2.136).
            #[doc(hidden)]
            pub const __MPC_K_X: [[f64; #nz_l]; #nx_l] = [#(#k_cols),*];
            #row_tables
            /// 1/‖K_x,i W⁻¹‖ per entry of z (distances to its bounds in the ball).
            #[doc(hidden)]
            pub const __MPC_INV_NORM_Z_X: [f64; #nz_l] = #inv_norm_z;
            /// The certified ball's scaling W = diag(max |K_x,ij|, |D_x,ij|).
            #[doc(hidden)]
            pub const __MPC_BALL_W_X: [f64; #nx_l] = #ball_w;
        }
    };
    Some((consts, quote!(#f64_impl #f32_impl)))
}

/// `FixedState<T, …>`, the type of the controller's `__mpc_fixed`.
/// (`rt`: `::mpc::__private` in the struct, `__mpc` in the private block).
pub fn state_ty(p: &Plan<'_>, rt: &TokenStream) -> TokenStream {
    let (nx_l, nz_l, mip_l) = (&p.l.nx, &p.l.nz, &p.l.mip);
    quote!(#rt::controller::fixed::FixedState<T, #nx_l, #nz_l, #mip_l>)
}

/// `&<Plant as Fixed<T, …>>::FIXED`.
pub fn tables_ref(p: &Plan<'_>) -> TokenStream {
    let (name, nx_l, nz_l, mip_l) = (p.name, &p.l.nx, &p.l.nz, &p.l.mip);
    quote!(&<#name as __mpc::controller::fixed::Fixed<T, #nx_l, #nz_l, #mip_l>>::FIXED)
}

/// The where-clause bound `Plant: Fixed<T, …>,` (fixed path only).
pub fn bound(p: &Plan<'_>) -> Option<TokenStream> {
    let (name, nx_l, nz_l, mip_l) = (p.name, &p.l.nx, &p.l.nz, &p.l.mip);
    p.fixed
        .then(|| quote!(#name: __mpc::controller::fixed::Fixed<T, #nx_l, #nz_l, #mip_l>,))
}

/// Recomputes z_off, s_off for the references of `this` (`__mpc_s` or `self`).
pub fn set_references(p: &Plan<'_>, this: TokenStream) -> Option<TokenStream> {
    let tab = tables_ref(p);
    let data = super::limits::data_expr(p, &this);
    p.fixed.then(|| {
        quote! {
            #this.__mpc_fixed.set_references(
                &#data,
                #tab,
                &#this.__mpc_ws.x_ref,
                &#this.__mpc_ws.u_ref,
            );
        }
    })
}

/// The step's fast path: the unconstrained optimum when it is certified feasible.
pub fn fast_path(p: &Plan<'_>, unshift_u1: &Option<TokenStream>) -> Option<TokenStream> {
    let tab = tables_ref(p);
    let bounds = super::limits::fixed_bounds(&quote!(self));
    let nu_l = &p.l.nu;
    let tracking_off = (!p.s.m_target.is_empty()).then(|| quote!(&&!self.__mpc_ws.output_tracking));
    p.fixed.then(|| {
        quote! {
            // The unconstrained path (`controller::fixed`): when x(0) is finite and
            // z = K_x x(0) + z_off meets the input bounds and every row W z ≤ v (certified by
            // the ball around the last state whose slacks were evaluated, or evaluated now),
            // z is the QP's optimum (H ≻ 0) and the step is one product.
            if self.__mpc_settings.max_iter > 0
                #tracking_off
                && __mpc::controller::fixed::try_unconstrained(
                    #tab,
                    #bounds,
                    &mut self.__mpc_fixed,
                    x,
                    &mut self.__mpc_ws.z_unc,
                )
            {
                // (Into z_unc first: a failed attempt leaves the last plan in u_seq, the
                // shifted-plan candidate of a general step that does not finish.)
                self.__mpc_ws.u_seq = self.__mpc_ws.z_unc;
                __mpc::qp::dense::DenseSolver::<T>::clear_active_set(&mut self.__mpc_ws.iwork);
                // (x_prev, u_prev serve rate bounds and the observer only: not here.)
                let mut u = [T::zero(); #nu_l];
                u.copy_from_slice(&self.__mpc_ws.u_seq[..#nu_l]);
                #unshift_u1
                return ::core::result::Result::Ok(__mpc::controller::Step {
                    u,
                    status: __mpc::controller::MpcStatus::Solved,
                    iterations: 0,
                    max_slack: T::zero(),
                });
            }
        }
    })
}
