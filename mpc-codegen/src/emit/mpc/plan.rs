//! What every emitted item of one compile-time controller is derived from, computed once:
//! the sizes as literals, whether the fixed-size unconstrained path applies, the operating
//! point, the names.

use super::controller_ident;
use super::fixed::FixedRows;
use super::usz;
use crate::parse::attr::Matrix;
use crate::parse::mpc::MpcDecl;
use crate::synth::discretize::c_times;
use crate::synth::mpc::MpcSynth;
use mpc_runtime::condense::Indexing;
use proc_macro2::{Ident, Literal};
use quote::format_ident;

/// The sizes of the controller as unsuffixed literals.
pub struct Lits {
    pub nx: Literal,
    pub nu: Literal,
    pub ny: Literal,
    pub nh: Literal,
    pub nz: Literal,
    pub np: Literal,
    pub min: Literal,
    pub meq: Literal,
    pub ns: Literal,
    pub nun: Literal,
    pub nd: Literal,
    /// Rows of the fixed path's screen.
    pub mip: Literal,
}

/// The plan of one compile-time controller.
pub struct Plan<'a> {
    pub decl: &'a MpcDecl,
    pub s: &'a MpcSynth,
    /// The user's struct.
    pub name: &'a Ident,
    /// `PlantMpc`.
    pub ctrl: Ident,
    /// `PlantStep`.
    pub step_ty: Ident,
    pub vis: &'a syn::Visibility,
    /// Re-emit the item (not when `control_affine` already did).
    pub with_item: bool,
    /// The operating point (x*, u*) of a linearised model.
    pub op: Option<(&'a [f64], &'a [f64])>,
    /// x*, zeros without an operating point.
    pub x_op: Vec<f64>,
    /// u*, zeros without an operating point.
    pub u_op: Vec<f64>,
    /// y* = C x* (ny entries), zeros without an operating point.
    pub y_op: Vec<f64>,
    /// The seed's indexing X = x(0..N−1).
    pub seed: bool,
    /// Offset-free tracking (an observer of d).
    pub observer: bool,
    /// State/input references are parameters.
    pub tracking: bool,
    /// The fixed-size unconstrained path (`controller::fixed`) applies.
    pub fixed: bool,
    pub fixed_rows: FixedRows,
    pub l: Lits,
}

impl<'a> Plan<'a> {
    pub fn new(
        decl: &'a MpcDecl,
        s: &'a MpcSynth,
        item: &'a syn::ItemStruct,
        op: Option<(&'a [f64], &'a [f64])>,
        with_item: bool,
    ) -> Self {
        let (n, m, nh) = (s.n, s.m, s.horizon);
        let observer = s.offset_free;
        let fixed_rows = FixedRows::new(s);
        let fixed = fixed_applies(s, &fixed_rows);
        let name = &item.ident;
        let l = Lits {
            nx: usz(n),
            nu: usz(m),
            ny: usz(s.ny),
            nh: usz(nh),
            nz: usz(s.nz),
            np: usz(s.np),
            min: usz(s.m_in),
            meq: usz(s.m_eq),
            ns: usz(s.ns),
            nun: usz(nh * m),
            nd: usz(if observer { m } else { 0 }),
            mip: usz(fixed_rows.row.len()),
        };
        Plan {
            decl,
            s,
            name,
            ctrl: controller_ident(item),
            step_ty: format_ident!("{}Step", name, span = name.span()),
            vis: &item.vis,
            with_item,
            op,
            x_op: op.map_or(vec![0.0; n], |o| o.0.to_vec()),
            u_op: op.map_or(vec![0.0; m], |o| o.1.to_vec()),
            y_op: op.map_or(vec![0.0; s.ny], |o| c_times(&c_matrix(s), o.0)),
            seed: s.indexing == Some(Indexing::Seed),
            observer,
            tracking: s.layout[0].is_some(),
            fixed,
            fixed_rows,
            l,
        }
    }
}

/// C (ny×n) of the synthesised controller.
fn c_matrix(s: &MpcSynth) -> Matrix {
    Matrix {
        rows: s.ny,
        cols: s.n,
        data: s.c.clone(),
    }
}

/// Whether the fixed-size unconstrained path applies: the decision vector is U itself and,
/// between reference changes, only x(0) moves the unconstrained optimum; its gains are below
/// `fixed::GAIN_MAX`.
fn fixed_applies(s: &MpcSynth, fixed_rows: &FixedRows) -> bool {
    let n = s.n;
    let fixed = s.m_eq == 0
        && s.ns == 0
        && !s.prestabilized
        && s.t_z.is_empty()
        && s.layout[2].is_none()
        && s.layout[3].is_none()
        && !s.offset_free
        && s.nz == s.horizon * s.m
        && n > 0
        && s.nz > 0;
    let gain_max = mpc_runtime::controller::fixed::GAIN_MAX;
    fixed
        && (0..s.nz).all(|i| (0..n).all(|j| s.k_p[i * s.np + j].abs() <= gain_max))
        && fixed_rows
            .row
            .iter()
            .all(|&i| (0..n).all(|j| fixed_rows.d[i * s.np + j].abs() <= gain_max))
}
