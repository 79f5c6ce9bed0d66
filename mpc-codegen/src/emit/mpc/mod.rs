//! Stage 4 for `#[linear_mpc]`: the synthesised QP data as `pub const` tables on the user's
//! struct, and a receding-horizon controller type whose `step` solves the QP.
//!
//! For `#[linear_mpc(…)] pub struct Plant;` the emitted items are:
//!
//! - `impl Plant { pub const NX, NU, HORIZON, NZ, …; pub const A, B, A_BAR, B_BAR, H, F_X, K,
//!   COND_H, … }`: sizes and matrices, `f64`, row-major, usable in `const _: () = assert!(…)`;
//! - `impl Tables<f64> for Plant` and `impl Tables<f32> for Plant`: the same data as
//!   [`mpc_runtime::controller::MpcData`] (the `f32` copy converted at compile time);
//! - `pub struct PlantMpc<T = f64>`: fixed-size arrays only (no heap), the step's state one
//!   [`mpc_runtime::controller::Workspace`], with `new`, `step`, reference setters and `reset`;
//!   `step` calls [`mpc_runtime::controller::step`].
//!
//! The impls (`Tables`, `Fixed`, `KalmanTables`, the controller's) are emitted in one
//! `const _: () = { use ::mpc::__private as __mpc; … };` (`emit::private_impls`) and
//! write `__mpc::…`; the public items (the consts, the structs, `PlantStep`) stay outside with
//! full paths.
//!
//! [`ModelSource`] is the contract with `#[control_affine]`, which linearises a nonlinear model
//! and hands (A_c, B_c) here.
//!
//! One function per emitted item, all driven by one `plan::Plan` computed once:
//! `tables` (the table consts and the `Tables` impls), `fixed` (the fixed-size
//! unconstrained path), `controller` (the controller type), `self_check` (the optional
//! test module); `parametric` emits the controller of a model with struct-field parameters.
//! Discretisation and the shift into deviations are in [`crate::synth::discretize`], the
//! checks of the parametric case in [`crate::synth::check`], the stub after an error in
//! [`crate::emit::fallback`].

mod controller;
pub mod doc;
mod fixed;
mod kalman;
mod limits;
mod parametric;
mod plan;
mod self_check;
mod tables;

use crate::parse::attr::{Args, Matrix};
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{self as pmpc, DeclModel, MpcDecl};
use crate::synth::discretize::{discretize, shift_decl};
use crate::synth::mpc::{self as smpc, ModelSpans, MpcSynth};
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

/// Where the model (2.112) of an MPC comes from.
pub enum ModelSource {
    /// Discrete matrices (2.112).
    Discrete {
        /// A (n×n).
        a: Matrix,
        /// B (n×m).
        b: Matrix,
    },
    /// Continuous matrices, discretised by zero-order hold at compile time.
    Continuous {
        /// A_c (n×n).
        a_c: Matrix,
        /// B_c (n×m).
        b_c: Matrix,
        /// Sample time.
        ts: f64,
    },
    /// A continuous model linearised at an operating point (x*, u*) (the Jacobians of a
    /// `control_affine` model without parameters, as numbers). The controller then works in
    /// deviations: `step` takes the absolute state, subtracts x*, and returns u* + δu; declared
    /// bounds and references are absolute. `ts` is used when the attribute has no
    /// `sample_time`.
    ContinuousAt {
        /// A_c = ∂(f + g u*)/∂x at x*.
        a_c: Matrix,
        /// B_c = g(x*).
        b_c: Matrix,
        /// The model's own sample time, if it has one (the attribute's `sample_time` wins).
        ts: Option<f64>,
        /// Operating point x*.
        x_op: Vec<f64>,
        /// Operating input u*.
        u_op: Vec<f64>,
        /// The model's state and input names (the defaults of `state_names`, `input_names`).
        names: (Vec<String>, Vec<String>),
    },
    /// Jacobians at the operating point. With no parameters they are numbers (pass
    /// [`ModelSource::ContinuousAt`]); with struct-field parameters they are emitted code
    /// evaluated in the controller's constructor.
    Linearized {
        /// ∂f/∂x entries as code.
        a_c: Vec<Vec<TokenStream>>,
        /// ∂(f + g u)/∂u entries as code.
        b_c: Vec<Vec<TokenStream>>,
        /// The model's own sample time, if it has one (the attribute's `sample_time` wins).
        ts: Option<f64>,
        /// The struct fields the entries depend on.
        params: Vec<Ident>,
        /// Operating point x*.
        x_op: Vec<f64>,
        /// Operating input u*.
        u_op: Vec<f64>,
    },
}

/// A float literal token that survives printing and parsing: `-` is a separate token.
fn lit(v: f64) -> TokenStream {
    let a = Literal::f64_suffixed(v.abs());
    if v.is_sign_negative() && v != 0.0 {
        quote!(-#a)
    } else {
        quote!(#a)
    }
}

fn arr(v: &[f64]) -> TokenStream {
    let items = v.iter().map(|x| lit(*x));
    quote!([#(#items),*])
}

fn lit_t(v: f64) -> TokenStream {
    let l = lit(v);
    quote!(T::lit(#l))
}

fn usz(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

/// Expands `#[linear_mpc(args)]` on `item` with the model given by `source` (the entry point
/// for `#[control_affine]`, which removes the `linear_mpc` attribute, emits the item itself and
/// calls this). `args` must not contain `a`, `b`, `a_c`, `b_c`. The item is not re-emitted.
pub fn expand_with_model(
    args: TokenStream,
    item: &syn::ItemStruct,
    source: ModelSource,
) -> TokenStream {
    let cx = Ctxt::new();
    let out = if let ModelSource::Linearized {
        a_c,
        b_c,
        ts,
        params,
        x_op,
        u_op,
    } = &source
    {
        let span = item.ident.span();
        Args::parse(args)
            .map_err(|e| cx.syn_error(e))
            .ok()
            .and_then(|args| pmpc::parse(&args, &cx, span, true))
            .and_then(|decl| {
                let decl = shift_decl(&decl, x_op, u_op);
                if let Some(c) = &decl.c_api {
                    cx.error_at(c.span, "`c_api` needs a model known at compile time: this controller's model depends on the struct's fields (its constructor takes them at run time); remove `c_api` or the fields");
                }
                let model = parametric::ParamModel {
                    a_c,
                    b_c,
                    ts: *ts,
                    params,
                    x_op,
                    u_op,
                };
                parametric::emit(&cx, &decl, item, &model)
            })
    } else {
        synthesize_with_model(&cx, args, item, &source).map(|s| {
            let op_ref = s.op.as_ref().map(|(x, u)| (&x[..], &u[..]));
            let mut out = emit_with(&s.decl, &s.synth, item, op_ref, false);
            out.extend(capi(&s.decl, &s.synth, item));
            out
        })
    };
    finish_with(cx, out, item, false)
}

/// A controller synthesised from a [`ModelSource`] with numeric matrices (what
/// [`expand_with_model`] emits, and what the `mpc-codegen report` shows).
pub struct Synthesized {
    /// The declaration, in deviations from the operating point when there is one.
    pub decl: MpcDecl,
    /// The QP data.
    pub synth: MpcSynth,
    /// The operating point (x*, u*) of a linearised model.
    pub op: Option<(Vec<f64>, Vec<f64>)>,
}

/// Stages 1–3 of [`expand_with_model`] for a model with numeric matrices: the arguments parsed,
/// the model discretised, the QP data synthesised. Errors go to `cx`. A
/// [`ModelSource::Linearized`] model has no compile-time tables (they are built when the
/// controller is constructed): `None`, with an error.
pub fn synthesize_with_model(
    cx: &Ctxt,
    args: TokenStream,
    item: &syn::ItemStruct,
    source: &ModelSource,
) -> Option<Synthesized> {
    let span = item.ident.span();
    if matches!(source, ModelSource::Linearized { .. }) {
        cx.error_at(
            span,
            "the MPC tables of a model with struct-field parameters are computed when the controller is constructed, not at compile time",
        );
        return None;
    }
    Args::parse(args)
        .map_err(|e| cx.syn_error(e))
        .ok()
        .and_then(|args| pmpc::parse(&args, cx, span, true))
        .and_then(|decl| {
            let spans = ModelSpans { a: None, b: None };
            let (a, b) = discretize(cx, &decl, source, &spans)?;
            let op = match source {
                ModelSource::ContinuousAt { x_op, u_op, .. } => {
                    if x_op.len() != a.rows || u_op.len() != b.cols {
                        cx.error_at(
                            span,
                            "operating point sizes do not match the model (compiler bug)",
                        );
                        return None;
                    }
                    Some((x_op.clone(), u_op.clone()))
                }
                _ => None,
            };
            let decl = match &op {
                Some((x, u)) => shift_decl(&decl, x, u),
                None => decl,
            };
            let mut synth = smpc::synthesize(cx, &decl, &a, &b, &spans)?;
            if let ModelSource::ContinuousAt { names, .. } = source {
                let sizes = (synth.n, synth.m, synth.ny);
                synth.names =
                    crate::synth::names::resolve(&decl, sizes, Some((&names.0, &names.1)));
            }
            Some(Synthesized { decl, synth, op })
        })
}

/// Combines the result with the collected errors: on error, the item, the errors and a stub.
pub fn finish(cx: Ctxt, out: Option<TokenStream>, item: &syn::ItemStruct) -> TokenStream {
    finish_with(cx, out, item, true)
}

fn finish_with(
    cx: Ctxt,
    out: Option<TokenStream>,
    item: &syn::ItemStruct,
    with_item: bool,
) -> TokenStream {
    let head = if with_item {
        quote!(#item)
    } else {
        TokenStream::new()
    };
    let err = match (cx.check(), out) {
        (Ok(()), Some(ts)) => return ts,
        (Ok(()), None) => {
            syn::Error::new(Span::call_site(), "linear_mpc: no output (compiler bug)")
        }
        (Err(e), _) => e,
    };
    let err = err.to_compile_error();
    let stub = super::fallback::linear_mpc(item);
    quote!(#head #err #stub)
}

/// The controller type's name: `Plant` → `PlantMpc`.
pub fn controller_ident(item: &syn::ItemStruct) -> Ident {
    format_ident!("{}Mpc", item.ident, span = item.ident.span())
}

/// The emitted items for a synthesised controller.
pub fn emit(decl: &MpcDecl, s: &MpcSynth, item: &syn::ItemStruct) -> TokenStream {
    let mut out = emit_with(decl, s, item, None, true);
    out.extend(capi(decl, s, item));
    out
}

/// The `extern "C"` entry points of the controller, when `c_api = …` asks for them.
fn capi(decl: &MpcDecl, s: &MpcSynth, item: &syn::ItemStruct) -> TokenStream {
    let ctrl = controller_ident(item);
    let observer_ny = s.kalman.as_ref().map(|_| s.ny);
    super::capi::controller(
        decl.c_api.as_ref(),
        &ctrl,
        (s.n, s.m, s.horizon),
        observer_ny,
        &limits::declared_kinds(s),
    )
}

/// [`emit`] with an operating point (x*, u*) for a linearised model (the controller works in
/// deviations, its API in absolute values), and without re-emitting the item when another
/// macro already did.
pub fn emit_with(
    decl: &MpcDecl,
    s: &MpcSynth,
    item: &syn::ItemStruct,
    op: Option<(&[f64], &[f64])>,
    with_item: bool,
) -> TokenStream {
    let p = plan::Plan::new(decl, s, item, op, with_item);
    let item_tok = if with_item {
        quote!(#item)
    } else {
        TokenStream::new()
    };
    let t = tables::consts(&p);
    let consts = tables::consts_impl(&p, &t);
    let data64 = tables::data_impl(&p, quote!(f64), false);
    let data32 = tables::data_impl(&p, quote!(f32), true);
    let (fixed_consts, fixed_impls) = fixed::tables(&p).unzip();
    let limit_tables = limits::tables(&p);
    let (controller, controller_impls) = controller::controller(&p);
    let self_check = decl.self_check.then(|| self_check::self_check(p.name, s));
    let fixed_bound = fixed::bound(&p);
    let (preview_consts, runtime_data) = super::runtime_data::emit(&super::runtime_data::Parts {
        name: p.name,
        ctrl: &p.ctrl,
        step_ty: &p.step_ty,
        s,
        op: op.is_some(),
        bounds: quote!(#fixed_bound),
    });
    let (kalman_consts, kalman_impls) = kalman::tables(&p).unzip();
    let kalman_methods = kalman::methods(&p, fixed_bound.clone());
    // The impls in one anonymous const with the runtime aliased `__mpc`.
    let impls = super::private_impls(quote! {
        #data64
        #data32
        #fixed_impls
        #kalman_impls
        #controller_impls
        #runtime_data
        #kalman_methods
    });
    quote! {
        #item_tok

        #consts
        #fixed_consts
        #limit_tables
        #kalman_consts
        #preview_consts

        #controller
        #impls

        #self_check
    }
}

/// The model as written in the declaration (discrete or continuous).
pub fn declared_source(decl: &MpcDecl) -> Option<(ModelSource, ModelSpans<'_>)> {
    match &decl.model {
        DeclModel::Discrete { a, b } => Some((
            ModelSource::Discrete {
                a: a.value.clone(),
                b: b.value.clone(),
            },
            ModelSpans {
                a: Some(&a.expr),
                b: Some(&b.expr),
            },
        )),
        DeclModel::Continuous { a_c, b_c, ts } => Some((
            ModelSource::Continuous {
                a_c: a_c.value.clone(),
                b_c: b_c.value.clone(),
                ts: ts.value,
            },
            ModelSpans {
                a: Some(&a_c.expr),
                b: Some(&b_c.expr),
            },
        )),
        DeclModel::External { .. } => None,
    }
}

/// Synthesises and emits a declaration whose model is written in it.
pub fn emit_declared(cx: &Ctxt, decl: &MpcDecl, item: &syn::ItemStruct) -> Option<TokenStream> {
    let s = synthesize_declared(cx, decl)?;
    Some(emit(decl, &s, item))
}

/// Discretises and synthesises a declaration whose model is written in it (the data
/// [`emit_declared`] emits). Errors go to `cx`.
pub fn synthesize_declared(cx: &Ctxt, decl: &MpcDecl) -> Option<MpcSynth> {
    let (source, spans) = declared_source(decl)?;
    let (a, b) = discretize(cx, decl, &source, &spans)?;
    smpc::synthesize(cx, decl, &a, &b, &spans)
}
