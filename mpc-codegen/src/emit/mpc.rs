//! Stage 4 for `#[linear_mpc]`: the synthesised QP data as `pub const` tables on the user's
//! struct, and a receding-horizon controller type whose `step` solves the QP.
//!
//! For `#[linear_mpc(…)] pub struct Plant;` the emitted items are:
//!
//! - `impl Plant { pub const NX, NU, HORIZON, NZ, …; pub const A, B, A_BAR, B_BAR, H, F_X, K,
//!   COND_H, … }`: sizes and matrices, `f64`, row-major, usable in `const _: () = assert!(…)`;
//! - `impl Tables<f64> for Plant` and `impl Tables<f32> for Plant`: the same data as
//!   [`mpc_runtime::controller::MpcData`] (the `f32` copy converted at compile time);
//! - `pub struct PlantMpc<T = f64>`: fixed-size arrays only (no heap), with `new`, `step`,
//!   reference setters and `reset`; `step` calls [`mpc_runtime::controller::step`].
//!
//! [`ModelSource`] is the contract with `#[control_affine]`, which linearises a nonlinear model
//! and hands (A_c, B_c) here.

use crate::parse::attr::{Args, Matrix};
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{self as pmpc, DeclModel, MpcDecl};
use crate::synth::mpc::{self as smpc, ModelSpans, MpcSynth};
use mpc_runtime::condense::Indexing;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote, quote_spanned};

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
        /// Sample time (NaN: take it from the attribute).
        ts: f64,
        /// Operating point x*.
        x_op: Vec<f64>,
        /// Operating input u*.
        u_op: Vec<f64>,
    },
    /// Jacobians at the operating point. With no parameters they are numbers (pass
    /// [`ModelSource::ContinuousAt`]); with struct-field parameters they are emitted code
    /// evaluated in the controller's constructor.
    Linearized {
        /// ∂f/∂x entries as code.
        a_c: Vec<Vec<TokenStream>>,
        /// ∂(f + g u)/∂u entries as code.
        b_c: Vec<Vec<TokenStream>>,
        /// Sample time.
        ts: f64,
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

/// Discretises a model source; errors spanned at `span`.
fn discretize(
    cx: &Ctxt,
    decl: &MpcDecl,
    source: &ModelSource,
    spans: &ModelSpans<'_>,
) -> Option<(Matrix, Matrix)> {
    match source {
        ModelSource::Discrete { a, b } => Some((a.clone(), b.clone())),
        ModelSource::Continuous { a_c, b_c, ts }
        | ModelSource::ContinuousAt { a_c, b_c, ts, .. } => {
            let ts = match &decl.model {
                DeclModel::External { ts: Some(t) } => &t.value,
                _ => ts,
            };
            if !(ts.is_finite() && *ts > 0.0) {
                cx.error_at(
                    decl.span,
                    "`linear_mpc` on a continuous model needs its sample time: add `sample_time = …` (seconds)",
                );
                return None;
            }
            let (n, m) = smpc::check_model(cx, decl.span, spans, a_c, b_c, ("A_c", "B_c"))?;
            let mut ad = vec![0.0; n * n];
            let mut bd = vec![0.0; n * m];
            let mut work = vec![0.0; mpc_runtime::zoh::zoh_work_len(n, m)];
            match mpc_runtime::zoh::zoh(
                &a_c.data, &b_c.data, n, m, *ts, &mut ad, &mut bd, &mut work,
            ) {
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
                    let msg = smpc::zoh_diagnosis(a_c, b_c, *ts, e);
                    match smpc::ts_expr(decl) {
                        Some(t) => cx.error_spanned_by(t, msg),
                        None => cx.error_at(decl.span, msg),
                    }
                    None
                }
            }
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
                emit_parametric(&cx, &decl, item, a_c, b_c, *ts, params, x_op, u_op)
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
            let synth = smpc::synthesize(cx, &decl, &a, &b, &spans)?;
            Some(Synthesized { decl, synth, op })
        })
}

/// The declaration in deviations from (x*, u*): bounds and references shifted.
fn shift_decl(decl: &MpcDecl, x_op: &[f64], u_op: &[f64]) -> MpcDecl {
    let mut d = decl.clone();
    let sub = |v: &mut Option<pmpc::Spanned<Vec<f64>>>, by: &[f64]| {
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

fn c_times(c: &Matrix, x: &[f64]) -> Vec<f64> {
    (0..c.rows)
        .map(|i| (0..c.cols.min(x.len())).map(|j| c.at(i, j) * x[j]).sum())
        .collect()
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
    let stub = stub(item);
    quote!(#head #err #stub)
}

/// The controller type's name: `Plant` → `PlantMpc`.
pub fn controller_ident(item: &syn::ItemStruct) -> Ident {
    format_ident!("{}Mpc", item.ident, span = item.ident.span())
}

/// After an error: the controller type with its methods, so user code sees one error, not a
/// cascade of "no method" errors. It never builds into a program (the error stops the build).
pub fn stub(item: &syn::ItemStruct) -> TokenStream {
    let ctrl = controller_ident(item);
    let vis = &item.vis;
    quote! {
        #[doc(hidden)]
        #vis struct #ctrl<T = f64>(::core::marker::PhantomData<T>);
        #[allow(dead_code, unused_variables, clippy::all)]
        impl<T: ::mpc::__private::Real> #ctrl<T> {
            /// Stub after a declaration error.
            pub fn new() -> Self { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn step<X>(&mut self, x: X) -> ::core::result::Result<::mpc::__private::controller::Step<T, 64>, ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_reference<X, U>(&mut self, x: X, u: U) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn set_output_reference<Y>(&mut self, y: Y) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn u_seq(&self) -> [T; 4096] { ::core::unreachable!() }
            /// Stub after a declaration error.
            pub fn reset(&mut self) { ::core::unreachable!() }
        }
    }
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
    super::capi::controller(decl.c_api.as_ref(), &ctrl, s.n, s.m, s.horizon)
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
    let name = &item.ident;
    let item_tok = if with_item {
        quote!(#item)
    } else {
        TokenStream::new()
    };
    let ctrl = controller_ident(item);
    let vis = &item.vis;
    let (n, m, nh) = (s.n, s.m, s.horizon);
    let nun = nh * m;
    let (nx_l, nu_l, ny_l, nh_l, nz_l, np_l) =
        (usz(n), usz(m), usz(s.ny), usz(nh), usz(s.nz), usz(s.np));
    let (min_l, meq_l, ns_l, nun_l) = (usz(s.m_in), usz(s.m_eq), usz(s.ns), usz(nun));
    let bounds = s.bounds;
    let seed = s.indexing == Some(Indexing::Seed);

    // Public tables (each distinct table emitted once: `TableSet`).
    let tables = std::cell::RefCell::new(TableSet::new(name, n, m, nh));
    let table = |id: &Ident, v: &[f64]| {
        let len = usz(v.len());
        let a = tables.borrow_mut().init(id, v);
        (len, a)
    };
    let mut consts = Vec::new();
    let mut push = |id: &str, doc: String, v: &[f64]| {
        let id = format_ident!("{}", id);
        let (len, a) = table(&id, v);
        consts.push(quote! {
            #[doc = #doc]
            #[allow(long_running_const_eval)]
            pub const #id: [f64; #len] = #a;
        });
    };
    push(
        "A",
        format!("Discrete state matrix A of x(k+1) = Ax(k) + Bu(k) (2.112), {n}×{n} row-major."),
        &s.a,
    );
    push(
        "B",
        format!("Discrete input matrix B (2.112), {n}×{m} row-major."),
        &s.b,
    );
    if s.ny > 0 {
        push(
            "C",
            format!("Output matrix C of y = Cx (2.112), {}×{n} row-major.", s.ny),
            &s.c,
        );
    }
    let idx = if seed {
        "the seed's indexing X = x(0..N−1) (2.127): u(N−1) enters no state and is left to its own weight"
    } else {
        "X = x(1..N), with the terminal weight on x(N)"
    };
    push(
        "A_BAR",
        format!(
            "Ā of X = Āx(0) + B̄U (2.131)–(2.132), {}×{n} row-major, in {idx}.",
            nh * n
        ),
        &s.a_bar,
    );
    push(
        "B_BAR",
        format!("B̄ of (2.131)–(2.132), {}×{nun} row-major.", nh * n),
        &s.b_bar,
    );
    push(
        "H",
        format!(
            "The QP Hessian H (2.135) in the decision vector z ({} entries: {}{}), row-major.",
            s.nz,
            if s.prestabilized {
                "V of u = −Kx + v"
            } else {
                "U (2.129)"
            },
            if s.ns > 0 {
                ", then one slack per softened channel"
            } else {
                ""
            }
        ),
        &s.h,
    );
    let fx: Vec<f64> = (0..s.nz)
        .flat_map(|i| s.f_p[i * s.np..i * s.np + n].to_vec())
        .collect();
    push(
        "F_X",
        format!("F_x of F = F_x x(0) + … (2.136), {}×{n} row-major.", s.nz),
        &fx,
    );
    let kx: Vec<f64> = (0..s.nz)
        .flat_map(|i| s.k_p[i * s.np..i * s.np + n].to_vec())
        .collect();
    push(
        "K",
        format!(
            "K = −H⁻¹F_x: the unconstrained optimum z = K x(0) (no reference), {}×{n}.",
            s.nz
        ),
        &kx,
    );
    if !s.p_term.is_empty() {
        push(
            "P",
            format!("Terminal weight P on x(N), {n}×{n}."),
            &s.p_term,
        );
    }
    if !s.k_lqr.is_empty() {
        push(
            "K_LQR",
            format!("LQR gain K of u = −Kx from the discrete Riccati equation, {m}×{n}."),
            &s.k_lqr,
        );
    }
    let u_op: Vec<f64> = op.map_or(vec![0.0; m], |o| o.1.to_vec());
    let x_op: Vec<f64> = op.map_or(vec![0.0; n], |o| o.0.to_vec());
    let absolute = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(&u_op)
            .map(|(b, o)| {
                if b.abs() < mpc_runtime::qp::NO_BOUND {
                    b + o
                } else {
                    *b
                }
            })
            .collect()
    };
    push(
        "U_MIN",
        "Input lower bounds (2.115); ±1e30 means none.".into(),
        &absolute(&s.u_min),
    );
    push(
        "U_MAX",
        "Input upper bounds (2.115).".into(),
        &absolute(&s.u_max),
    );
    if op.is_some() {
        push(
            "X_OP",
            "Operating point x* of the linearisation: the model (2.112) is in δx = x − x*.".into(),
            &x_op,
        );
        push(
            "U_OP",
            "Operating input u* of the linearisation: the model is in δu = u − u*.".into(),
            &u_op,
        );
    }
    let cond = lit(s.cond_h);
    let indexing_tok = if seed { quote!(Seed) } else { quote!(Terminal) };

    // Hidden solver tables.
    let mut hidden = Vec::new();
    let mut hid = Vec::new();
    for (id, v) in [
        ("LINV", &s.linv),
        ("F_P", &s.f_p),
        ("F0", &s.f0),
        ("K_P", &s.k_p),
        ("K0", &s.k0),
        ("W", &s.w),
        ("WK_P", &s.wk_p),
        ("WK0", &s.wk0),
        ("V_P", &s.v_p),
        ("V0", &s.v0),
        ("G", &s.g),
        ("Q_P", &s.q_p),
        ("Q0", &s.q0),
        ("LB", &s.lb),
        ("UB", &s.ub),
        ("T_Z", &s.t_z),
        ("T_P", &s.t_p),
        ("DU_MIN", &s.du_min),
        ("DU_MAX", &s.du_max),
        ("L_OBS", &s.l_obs),
        ("M_TARGET", &s.m_target),
        ("U_MIN_DEV", &s.u_min),
        ("U_MAX_DEV", &s.u_max),
    ] {
        let ident = format_ident!("__MPC_{}", id);
        let (len, a) = table(&ident, v);
        hidden.push(quote! {
            #[doc(hidden)]
            pub const #ident: [f64; #len] = #a;
        });
        hid.push((id.to_lowercase(), ident));
    }
    let opt = |o: Option<usize>| match o {
        Some(v) => {
            let v = usz(v);
            quote!(::core::option::Option::Some(#v))
        }
        None => quote!(::core::option::Option::None),
    };
    let (lx, lu, ld, lp) = (
        opt(s.layout[0]),
        opt(s.layout[1]),
        opt(s.layout[2]),
        opt(s.layout[3]),
    );
    let observer = s.offset_free;
    let data_for = |ty: TokenStream, f32: bool| {
        let fields = hid
            .iter()
            .filter(|(id, _)| !id.ends_with("_dev"))
            .map(|(id, ident)| {
                let f = format_ident!("{}", id);
                if f32 {
                    quote!(#f: &::mpc::__private::controller::cast_f32(&#name::#ident))
                } else {
                    quote!(#f: &#name::#ident)
                }
            });
        let tab = |c: TokenStream| {
            if f32 {
                quote!(&::mpc::__private::controller::cast_f32(&#name::#c))
            } else {
                quote!(&#name::#c)
            }
        };
        let (ta, tb) = if observer {
            (tab(quote!(A)), tab(quote!(B)))
        } else {
            (quote!(&[]), quote!(&[]))
        };
        let (tumin, tumax) = (tab(quote!(__MPC_U_MIN_DEV)), tab(quote!(__MPC_U_MAX_DEV)));
        quote! {
            impl ::mpc::__private::controller::Tables<#ty> for #name {
                const DATA: ::mpc::__private::controller::MpcData<'static, #ty> =
                    ::mpc::__private::controller::MpcData {
                        nx: #nx_l,
                        nu: #nu_l,
                        horizon: #nh_l,
                        np: #np_l,
                        dims: #name::QP_DIMS,
                        layout: ::mpc::__private::controller::Layout {
                            x_ref: #lx,
                            u_ref: #lu,
                            dist: #ld,
                            u_prev: #lp,
                        },
                        #(#fields,)*
                        u_min: #tumin,
                        u_max: #tumax,
                        a: #ta,
                        b: #tb,
                        ny: #ny_l,
                    };
            }
        }
    };
    let data64 = data_for(quote!(f64), false);
    let data32 = data_for(quote!(f32), true);

    let unshift_u1 = op.is_some().then(|| {
        quote! {
            for (v, o) in u.iter_mut().zip(#name::U_OP.iter()) {
                *v += T::lit(*o);
            }
        }
    });
    // The fixed-size unconstrained path (`controller::fixed`): the decision vector is U itself
    // and, between reference changes, only x(0) moves the unconstrained optimum.
    let fixed = s.m_eq == 0
        && s.ns == 0
        && !s.prestabilized
        && s.t_z.is_empty()
        && s.layout[2].is_none()
        && s.layout[3].is_none()
        && !observer
        && s.nz == nun
        && n > 0
        && s.nz > 0;
    let fixed_rows = FixedRows::new(s);
    let gain_max = mpc_runtime::controller::fixed::GAIN_MAX;
    let fixed = fixed
        && (0..s.nz).all(|i| (0..n).all(|j| s.k_p[i * s.np + j].abs() <= gain_max))
        && fixed_rows
            .row
            .iter()
            .all(|&i| (0..n).all(|j| fixed_rows.d[i * s.np + j].abs() <= gain_max));
    let mip_l = usz(fixed_rows.row.len());
    let fixed_tables = fixed.then(|| {
        let cols = |t: &[f64], rows: usize, j: usize| -> Vec<f64> {
            (0..rows).map(|i| t[i * s.np + j]).collect()
        };
        let k_cols = (0..n).map(|j| arr(&cols(&s.k_p, s.nz, j)));
        let fx = &fixed_rows;
        let d_cols = (0..n).map(|j| {
            let col: Vec<f64> = fx.row.iter().map(|&i| fx.d[i * s.np + j]).collect();
            arr(&col)
        });
        let no_bound = mpc_runtime::qp::NO_BOUND;
        let (lb, ub) = if bounds {
            (s.lb.clone(), s.ub.clone())
        } else {
            (vec![-no_bound; s.nz], vec![no_bound; s.nz])
        };
        // The ball (`controller::fixed`) covers the bounded entries of z (rows ∓K_x) and the
        // screened rows of D_x; its scaling w_j = max |entry| of column j over them, and each
        // one's 1/‖· W⁻¹‖ (INV_FREE: does not depend on x(0), or not bounded).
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
        let (inv_norm, inv_norm_z, ball_w) = (arr(&inv_norm), arr(&inv_norm_z), arr(&w));
        let rows = fx.row.iter().map(|&i| usz(i));
        let pairs = fx.pair.iter().map(|p| match p {
            Some(j) => {
                let j = usz(*j);
                quote!(#j)
            }
            None => quote!(::mpc::__private::controller::fixed::NO_PAIR),
        });
        let (lb, ub) = (arr(&lb), arr(&ub));
        let fixed_for = |ty: TokenStream, f32: bool| {
            let (cols_cast, cast) = if f32 {
                (
                    quote!(::mpc::__private::controller::fixed::cast_cols_f32),
                    quote!(::mpc::__private::controller::cast_f32),
                )
            } else {
                (TokenStream::new(), TokenStream::new())
            };
            quote! {
                impl ::mpc::__private::controller::fixed::Fixed<#ty, #nx_l, #nz_l, #mip_l> for #name {
                    const FIXED: ::mpc::__private::controller::fixed::FixedTables<'static, #ty, #nx_l, #nz_l, #mip_l> =
                        ::mpc::__private::controller::fixed::FixedTables {
                            k_x: &#cols_cast(&#name::__MPC_K_X),
                            lb: &#cast(&#name::__MPC_LB_X),
                            ub: &#cast(&#name::__MPC_UB_X),
                            d_x: &#cols_cast(&#name::__MPC_D_X),
                            inv_norm: &#cast(&#name::__MPC_INV_NORM_X),
                            inv_norm_z: &#cast(&#name::__MPC_INV_NORM_Z_X),
                            ball_w: &#cast(&#name::__MPC_BALL_W_X),
                            row: &#name::__MPC_ROW_X,
                            pair: &#name::__MPC_PAIR_X,
                        };
                }
            }
        };
        let (f64_impl, f32_impl) = (fixed_for(quote!(f64), false), fixed_for(quote!(f32), true));
        quote! {
            #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
            impl #name {
                /// K_x by columns (`controller::fixed`): entry [j][i] is the gain of x(0)_j in
                /// z_unc,i of (2.136).
                #[doc(hidden)]
                pub const __MPC_K_X: [[f64; #nz_l]; #nx_l] = [#(#k_cols),*];
                #[doc(hidden)]
                pub const __MPC_LB_X: [f64; #nz_l] = #lb;
                #[doc(hidden)]
                pub const __MPC_UB_X: [f64; #nz_l] = #ub;
                /// D_x = (V_p − W K_p) restricted to x(0), by columns, one row per pair of
                /// opposite rows: the slacks of the rows (2.118) at the unconstrained optimum are
                /// D_x x(0) + s_off.
                #[doc(hidden)]
                pub const __MPC_D_X: [[f64; #mip_l]; #nx_l] = [#(#d_cols),*];
                /// 1/‖D_x,i W⁻¹‖ (INV_FREE for rows independent of x(0)).
                #[doc(hidden)]
                pub const __MPC_INV_NORM_X: [f64; #mip_l] = #inv_norm;
                /// 1/‖K_x,i W⁻¹‖ per entry of z (distances to its bounds in the ball).
                #[doc(hidden)]
                pub const __MPC_INV_NORM_Z_X: [f64; #nz_l] = #inv_norm_z;
                /// The certified ball's scaling W = diag(max |K_x,ij|, |D_x,ij|).
                #[doc(hidden)]
                pub const __MPC_BALL_W_X: [f64; #nx_l] = #ball_w;
                /// The row of W z ≤ v each row of D_x is.
                #[doc(hidden)]
                pub const __MPC_ROW_X: [usize; #mip_l] = [#(#rows),*];
                /// Its opposite row (D negated), or none.
                #[doc(hidden)]
                pub const __MPC_PAIR_X: [usize; #mip_l] = [#(#pairs),*];
            }
            #f64_impl
            #f32_impl
        }
    });
    // With the fixed path the rows are screened there; the general path needs no screen then.
    let screen_len = if fixed {
        quote!(0)
    } else {
        quote!(::mpc::__private::qp::screen::work_len(#min_l, #np_l))
    };
    // The general path's ball screen (row norms once, here), for controllers without the
    // fixed path, which screens the rows itself.
    let init_screen = (!fixed).then(|| {
        quote! {
            ::mpc::__private::controller::init_screen(
                &<#name as ::mpc::__private::controller::Tables<T>>::DATA,
                &mut __mpc_s.__mpc_screen,
            );
        }
    });
    let fixed_ty = quote!(::mpc::__private::controller::fixed::FixedState<T, #nx_l, #nz_l, #mip_l>);
    let fixed_tab = quote!(&<#name as ::mpc::__private::controller::fixed::Fixed<T, #nx_l, #nz_l, #mip_l>>::FIXED);
    let fixed_bound = fixed.then(
        || quote!(#name: ::mpc::__private::controller::fixed::Fixed<T, #nx_l, #nz_l, #mip_l>,),
    );
    let z_off_field = fixed.then(|| quote!(__mpc_fixed: #fixed_ty,));
    let z_off_default = fixed.then(|| {
        quote! {
            // z_off, s_off for the declared references (`controller::fixed`).
            __mpc_s.__mpc_fixed.set_references(
                &<#name as ::mpc::__private::controller::Tables<T>>::DATA,
                #fixed_tab,
                &__mpc_s.__mpc_x_ref,
                &__mpc_s.__mpc_u_ref,
            );
        }
    });
    let z_off_set = fixed.then(|| {
        quote! {
            // z_off, s_off for the new references (`controller::fixed`).
            self.__mpc_fixed.set_references(
                &<#name as ::mpc::__private::controller::Tables<T>>::DATA,
                #fixed_tab,
                &self.__mpc_x_ref,
                &self.__mpc_u_ref,
            );
        }
    });
    let tracking_off = (!s.m_target.is_empty()).then(|| quote!(&&!self.__mpc_output_tracking));
    let fast_path = fixed.then(|| {
        quote! {
            // The unconstrained path (`controller::fixed`): when x(0) is finite and
            // z = K_x x(0) + z_off meets the input bounds and every row W z ≤ v (certified by
            // the ball around the last state whose slacks were evaluated, or evaluated now),
            // z is the QP's optimum (H ≻ 0) and the step is one product.
            if self.__mpc_settings.max_iter > 0
                #tracking_off
                && ::mpc::__private::controller::fixed::try_unconstrained(
                    #fixed_tab,
                    &mut self.__mpc_fixed,
                    x,
                    &mut self.__mpc_z_unc,
                )
            {
                // (Into z_unc first: a failed attempt leaves the last plan in u_seq, the
                // shifted-plan candidate of a general step that does not finish.)
                self.__mpc_u_seq = self.__mpc_z_unc;
                ::mpc::__private::qp::dense::DenseSolver::<T>::clear_active_set(&mut self.__mpc_iwork);
                // (x_prev, u_prev serve rate bounds and the observer only: not here.)
                let mut u = [T::zero(); #nu_l];
                u.copy_from_slice(&self.__mpc_u_seq[..#nu_l]);
                #unshift_u1
                return ::core::result::Result::Ok(::mpc::__private::controller::Step {
                    u,
                    status: ::mpc::__private::controller::MpcStatus::Solved,
                    iterations: 0,
                    max_slack: T::zero(),
                });
            }
        }
    });

    // The controller.
    let tracking = s.layout[0].is_some();
    let nd = if observer { m } else { 0 };
    let nd_l = usz(nd);
    let out_track0 = s.output_tracking0;
    let max_iter = s.max_iterations.map(|k| {
        let k = Literal::u32_unsuffixed(k);
        quote!(settings.max_iter = #k;)
    });
    let step_doc = String::from(
        "One receding-horizon step (2.113)–(2.114) from the measured state `x`: solves the \
         condensed QP (2.116)–(2.119) warm-started from the previous active set and returns \
         u(k+0) (the whole sequence U (2.129) is `u_seq()`), the status and the iterations. A \
         non-finite state is an error before any solve. When the QP is not solved (status \
         `Infeasible`, `MaxIterations`, `NumericalError`), `u` is the fallback: the \
         unconstrained optimum clipped to the input (and rate) bounds.",
    );
    let step_doc_fixed = fixed.then(|| {
        String::from(
            "First the fixed-size unconstrained path (`mpc::controller::fixed`): the \
             unconstrained optimum z = K_x x(0) + z_off (2.136) — z_off the reference part, \
             kept from `set_reference` — is the QP's answer when it meets the input bounds and \
             every row W z ≤ v (2.118); both are certified by a ball around the last state \
             where they were evaluated (the slacks are affine in x(0)), else evaluated by \
             fixed-size products and the ball re-centred. Only when that fails is the QP set \
             up and solved.",
        )
    });
    let step_doc_fixed = step_doc_fixed.map(|d| quote!(#[doc = ""] #[doc = #d]));
    // With an operating point: the API is absolute, the controller works in deviations.
    let (shift_x, unshift_u, shift_ref, shift_yref) = if op.is_some() {
        let y_op = if s.ny > 0 {
            let c = Matrix {
                rows: s.ny,
                cols: n,
                data: s.c.clone(),
            };
            c_times(&c, &x_op)
        } else {
            Vec::new()
        };
        let y_op_arr = arr(&y_op);
        (
            quote! {
                let mut __mpc_dx = *x;
                for (i, v) in __mpc_dx.iter_mut().enumerate() {
                    *v -= T::lit(#name::X_OP[i]);
                }
                let x = &__mpc_dx;
            },
            quote! {
                for chunk in u_seq.chunks_exact_mut(#nu_l) {
                    for (v, o) in chunk.iter_mut().zip(#name::U_OP.iter()) {
                        *v += T::lit(*o);
                    }
                }
            },
            quote! {
                let mut __mpc_dx = *x_r;
                for (i, v) in __mpc_dx.iter_mut().enumerate() {
                    *v -= T::lit(#name::X_OP[i]);
                }
                let mut __mpc_du = *u_r;
                for (i, v) in __mpc_du.iter_mut().enumerate() {
                    *v -= T::lit(#name::U_OP[i]);
                }
                let (x_r, u_r) = (&__mpc_dx, &__mpc_du);
            },
            quote! {
                let __mpc_y_op: [f64; #ny_l] = #y_op_arr;
                let mut __mpc_dy = *y_r;
                for (i, v) in __mpc_dy.iter_mut().enumerate() {
                    *v -= T::lit(__mpc_y_op[i]);
                }
                let y_r = &__mpc_dy;
            },
        )
    } else {
        Default::default()
    };
    let set_ref = tracking.then(|| {
        quote! {
            /// Sets the state and input references x_r, u_r tracked from the next step on:
            /// the cost becomes Σ (x−x_r)ᵀQ(x−x_r) + (u−u_r)ᵀR(u−u_r). A non-finite entry is an
            /// error and changes nothing.
            pub fn set_reference(&mut self, x_r: &[T; #nx_l], u_r: &[T; #nu_l]) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> {
                #shift_ref
                ::mpc::__private::controller::set_reference(&mut self.__mpc_state(), x_r, u_r)?;
                #z_off_set
                ::core::result::Result::Ok(())
            }
            /// The state and input references in use (targets, with an output reference), in the
            /// controller's coordinates: deviations from the operating point for a linearised model.
            pub fn reference(&self) -> (&[T; #nx_l], &[T; #nu_l]) {
                (&self.__mpc_x_ref, &self.__mpc_u_ref)
            }
        }
    });
    let set_out = (!s.m_target.is_empty()).then(|| {
        quote! {
            /// Sets the output reference y_r: at every step the state and input targets solve
            /// x_s = A x_s + B(u_s + d̂), C x_s = y_r (d̂ the disturbance estimate, 0 without
            /// offset-free tracking). A non-finite entry is an error and changes nothing.
            pub fn set_output_reference(&mut self, y_r: &[T; #ny_l]) -> ::core::result::Result<(), ::mpc::__private::controller::MpcError> {
                let mut st = self.__mpc_state();
                #shift_yref
                ::mpc::__private::controller::set_output_reference(&<#name as ::mpc::__private::controller::Tables<T>>::DATA, &mut st, y_r)
            }
        }
    });
    let dist = observer.then(|| {
        quote! {
            /// The estimate d̂ of the constant input disturbance (x(k+1) = Ax + B(u + d)).
            pub fn disturbance(&self) -> &[T; #nd_l] {
                &self.__mpc_d_hat
            }
        }
    });
    let self_check = decl.self_check.then(|| self_check(name, s));
    let doc_ctrl = format!(
        "Receding-horizon controller generated by `#[linear_mpc]` from `{name}`: {n} states, {m} inputs, horizon {nh}, {} QP variables, {} inequality rows, {} equality rows, cond(H) = {:.4e}. Fixed-size arrays only: no heap.",
        s.nz, s.m_in, s.m_eq, s.cond_h
    );
    let doc_impl = format!(
        "Compile-time tables of the MPC generated by `#[linear_mpc]` for `{name}` (row-major `f64`)."
    );
    // NX, NU, NY are the model macro's when stacked on `control_affine` (same meaning for NX, NU).
    let sizes = with_item.then(|| {
        quote! {
            /// Number of states n.
            pub const NX: usize = #nx_l;
            /// Number of inputs m.
            pub const NU: usize = #nu_l;
            /// Number of outputs (rows of C; 0 without C).
            pub const NY: usize = #ny_l;
        }
    });
    let step_ty = format_ident!("{}Step", name, span = name.span());
    let runtime_data = super::runtime_data::emit(&super::runtime_data::Parts {
        name,
        ctrl: &ctrl,
        step_ty: &step_ty,
        s,
        op: op.is_some(),
        bounds: quote!(#fixed_bound),
    });
    let new_doc = format!(
        "A controller in `f64` with no history (cold start) and the declared references; for \
         `f32` use `{ctrl}::<f32>::default()`."
    );
    let bounds_tok = if bounds { quote!(true) } else { quote!(false) };

    let init_in_place = init_in_place_tokens(&InPlaceParts {
        name,
        ctrl: &ctrl,
        fixed_bound: fixed_bound.clone(),
        max_iter: max_iter.clone(),
        z_off_write: fixed.then(|| {
            quote! {
                ::core::ptr::addr_of_mut!((*p).__mpc_fixed).write(<#fixed_ty>::new(
                    &<#name as ::mpc::__private::controller::Tables<T>>::DATA,
                    #fixed_tab,
                    &[],
                    &[],
                ));
            }
        }),
        refs: [
            s.x_ref0.iter().map(|v| lit_t(*v)).collect(),
            s.u_ref0.iter().map(|v| lit_t(*v)).collect(),
            s.y_ref0.iter().map(|v| lit_t(*v)).collect(),
        ],
        out_track0,
        after: quote!(#init_screen #z_off_default),
    });
    let large_warning = large_warning(decl, s, &ctrl, fixed.then_some(fixed_rows.row.len()));
    quote! {
        #item_tok

        #[doc = #doc_impl]
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            #sizes
            /// Horizon N (2.113).
            pub const HORIZON: usize = #nh_l;
            /// Number of QP decision variables (N·m plus slacks).
            pub const N_VAR: usize = #nz_l;
            /// Number of slack variables of softened bounds.
            pub const NS: usize = #ns_l;
            /// Number of inequality rows W z ≤ v (2.118).
            pub const N_INEQ: usize = #min_l;
            /// Number of equality rows G z = q (2.117).
            pub const N_EQ: usize = #meq_l;
            /// Length of the parameter vector p = [x(0); x_r; u_r; e; u(−1)].
            pub const NP: usize = #np_l;
            /// Condition number (2-norm) of H, checked at compile time.
            pub const COND_H: f64 = #cond;
            /// Indexing of A_BAR, B_BAR.
            pub const INDEXING: ::mpc::__private::condense::Indexing = ::mpc::__private::condense::Indexing::#indexing_tok;
            /// Sizes of the QP (2.116)–(2.119).
            pub const QP_DIMS: ::mpc::__private::qp::QpDims = ::mpc::__private::qp::QpDims {
                n: #nz_l,
                m_eq: #meq_l,
                m_in: #min_l,
                bounds: #bounds_tok,
            };
            #(#consts)*
            #(#hidden)*
        }

        #data64
        #data32
        #fixed_tables

        /// The result of one step of the generated controller.
        #vis type #step_ty<T = f64> = ::mpc::__private::controller::Step<T, #nu_l>;

        #[doc = #doc_ctrl]
        #[derive(Debug, Clone)]
        #vis struct #ctrl<T = f64> {
            __mpc_work: [T; ::mpc::__private::qp::dense::work_len(#name::QP_DIMS)],
            __mpc_iwork: [usize; ::mpc::__private::qp::dense::iwork_len(#name::QP_DIMS)],
            __mpc_p: [T; #np_l],
            __mpc_f: [T; #nz_l],
            __mpc_v: [T; #min_l],
            __mpc_q: [T; #meq_l],
            __mpc_z_unc: [T; #nz_l],
            __mpc_z: [T; #nz_l],
            __mpc_wz: [T; #min_l],
            __mpc_screen: [T; #screen_len],
            __mpc_u_seq: [T; #nun_l],
            #z_off_field
            __mpc_x_ref: [T; #nx_l],
            __mpc_u_ref: [T; #nu_l],
            __mpc_y_ref: [T; #ny_l],
            __mpc_d_hat: [T; #nd_l],
            __mpc_x_prev: [T; #nx_l],
            __mpc_u_prev: [T; #nu_l],
            __mpc_have_prev: bool,
            __mpc_output_tracking: bool,
            __mpc_settings: ::mpc::__private::qp::QpSettings<T>,
        }

        impl #ctrl<f64> {
            #[doc = #new_doc]
            pub fn new() -> Self {
                <Self as ::core::default::Default>::default()
            }
        }

        impl<T: ::mpc::__private::Real> ::core::default::Default for #ctrl<T>
        where
            #name: ::mpc::__private::controller::Tables<T>,
            #fixed_bound
        {
            /// A controller with no history (cold start) and the declared references, built
            /// in place and returned by value (one copy on the stack; see `SIZE_BYTES`).
            fn default() -> Self {
                <Self as ::mpc::__private::controller::place::InPlace>::new_by_value()
            }
        }

        #init_in_place

        #large_warning
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl<T: ::mpc::__private::Real> #ctrl<T>
        where
            #name: ::mpc::__private::controller::Tables<T>,
            #fixed_bound
        {
            /// Size of the controller in bytes: what `new()` or `default()` put on the stack.
            /// Above a thread's stack (2 MiB for `std::thread`) build it in place instead:
            /// `InPlace::new_boxed()` or [`Self::init_in_place`].
            pub const SIZE_BYTES: usize = ::core::mem::size_of::<Self>();

            /// Initialises the controller in caller storage (a `static`, a `Box::new_uninit()`,
            /// …) field by field, without building it anywhere else; returns it.
            pub fn init_in_place(slot: &mut ::core::mem::MaybeUninit<Self>) -> &mut Self {
                <Self as ::mpc::__private::controller::place::InPlace>::init_in_place(slot)
            }

            fn __mpc_state(&mut self) -> ::mpc::__private::controller::MpcState<'_, T> {
                ::mpc::__private::controller::MpcState {
                    work: &mut self.__mpc_work,
                    iwork: &mut self.__mpc_iwork,
                    p: &mut self.__mpc_p,
                    f: &mut self.__mpc_f,
                    v: &mut self.__mpc_v,
                    q: &mut self.__mpc_q,
                    z_unc: &mut self.__mpc_z_unc,
                    z: &mut self.__mpc_z,
                    wz: &mut self.__mpc_wz,
                    u_seq: &mut self.__mpc_u_seq,
                    x_ref: &mut self.__mpc_x_ref,
                    u_ref: &mut self.__mpc_u_ref,
                    y_ref: &mut self.__mpc_y_ref,
                    d_hat: &mut self.__mpc_d_hat,
                    x_prev: &mut self.__mpc_x_prev,
                    u_prev: &mut self.__mpc_u_prev,
                    have_prev: &mut self.__mpc_have_prev,
                    output_tracking: &mut self.__mpc_output_tracking,
                    screen: &mut self.__mpc_screen,
                }
            }

            #[doc = #step_doc]
            #step_doc_fixed
            pub fn step(&mut self, x: &[T; #nx_l]) -> ::core::result::Result<#step_ty<T>, ::mpc::__private::controller::MpcError> {
                #shift_x
                #fast_path
                self.__mpc_step_qp(x, ::core::option::Option::None, ::core::option::Option::None)
            }

            /// [`Self::step`] with a time budget: `stop` is called before every QP iteration
            /// (e.g. `&mut || Instant::now() >= deadline`, or a hardware timer read); when it
            /// returns true the solve ends and the step applies a sequence checked feasible at
            /// `x` — the shifted previous plan or the clipped optimum, of lower cost
            /// (`MpcStatus::Feasible(Unfinished::TimeLimit, which)`) — else the clipped fallback
            /// (`MpcStatus::TimeLimit`, state bounds not guaranteed). The active set reached is
            /// kept, so the next step continues from it.
            pub fn step_until(&mut self, x: &[T; #nx_l], stop: &mut dyn FnMut() -> bool) -> ::core::result::Result<#step_ty<T>, ::mpc::__private::controller::MpcError> {
                #shift_x
                #fast_path
                self.__mpc_step_qp(x, ::core::option::Option::Some(stop), ::core::option::Option::None)
            }

            /// The general step (`controller::step_until`) from the state in the controller's
            /// coordinates: parameter vector, ball screen, warm-started dual active-set solve.
            #[inline(never)]
            fn __mpc_step_qp(&mut self, x: &[T; #nx_l], stop: ::core::option::Option<&mut dyn FnMut() -> bool>, preview: ::core::option::Option<::mpc::__private::controller::Preview<'_, T>>) -> ::core::result::Result<#step_ty<T>, ::mpc::__private::controller::MpcError> {
                let settings = self.__mpc_settings;
                let mut st = self.__mpc_state();
                let (status, iterations, max_slack) = ::mpc::__private::controller::step_preview(
                    &<#name as ::mpc::__private::controller::Tables<T>>::DATA,
                    &settings,
                    &mut st,
                    x,
                    stop,
                    preview,
                )?;
                let mut u = [T::zero(); #nu_l];
                u.copy_from_slice(&self.__mpc_u_seq[..#nu_l]);
                #unshift_u1
                ::core::result::Result::Ok(::mpc::__private::controller::Step {
                    u,
                    status,
                    iterations,
                    max_slack,
                })
            }

            /// The optimal input sequence U = [u(k+0); …; u(k+N−1)] (2.114) of the last step
            /// (the fallback sequence when it was not solved; zeros before the first step).
            pub fn u_seq(&self) -> [T; #nun_l] {
                #[allow(unused_mut)]
                let mut u_seq = self.__mpc_u_seq;
                #unshift_u
                u_seq
            }

            /// Forgets the history: the warm-start active set, the previous input and state,
            /// and the disturbance estimate.
            pub fn reset(&mut self) {
                self.__mpc_iwork.fill(0);
                self.__mpc_have_prev = false;
                self.__mpc_d_hat.fill(T::zero());
            }

            /// The QP solver settings (iteration limit, tolerances, warm start).
            pub fn settings_mut(&mut self) -> &mut ::mpc::__private::qp::QpSettings<T> {
                &mut self.__mpc_settings
            }

            #set_ref
            #set_out
            #dist
        }

        #runtime_data
        #self_check
    }
}

/// The rows of the fixed path (`controller::fixed`): D = V_p − W K_p (m_in×np) and the rows
/// screened, each with its opposite row when there is one (D of that row is exactly −D of
/// the first, as for the two sides of a bound).
struct FixedRows {
    d: Vec<f64>,
    row: Vec<usize>,
    pair: Vec<Option<usize>>,
}

impl FixedRows {
    fn new(s: &MpcSynth) -> Self {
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

/// The optional `#[cfg(test)]` module: the condensed prediction Āx0 + B̄U (2.131) equals a
/// step-by-step simulation of (2.112), and K x0 is a stationary point of the QP cost.
fn self_check(name: &Ident, s: &MpcSynth) -> TokenStream {
    // `r#` dropped, case kept (`Plant`/`PLANT`); not the model's `__mpc_self_check_` prefix.
    let modname = format_ident!("__mpc_mpc_self_check_{}", name);
    let seed = s.indexing == Some(Indexing::Seed);
    let first = if seed { quote!(0) } else { quote!(1) };
    let (n, m, nh, nz) = (usz(s.n), usz(s.m), usz(s.horizon), usz(s.nz));
    let sp = name.span();
    let plain = !s.prestabilized && s.layout.iter().all(|l| l.is_none()) && s.ns == 0;
    let stationary = plain.then(|| {
        quote! {
            #[test]
            fn unconstrained_optimum_is_stationary() {
                // H (K x0) + F_x x0 = 0 (2.135)–(2.136).
                let x0: [f64; #n] = ::core::array::from_fn(|i| __mpc_rand(i as u64 + 77));
                let nz = #nz;
                for i in 0..nz {
                    let mut g = 0.0;
                    for j in 0..nz {
                        let mut kj = 0.0;
                        for l in 0..#n { kj += #name::K[j * #n + l] * x0[l]; }
                        g += #name::H[i * nz + j] * kj;
                    }
                    for l in 0..#n { g += #name::F_X[i * #n + l] * x0[l]; }
                    let scale = 1.0 + #name::H[i * nz + i].abs();
                    assert!(g.abs() <= 1e-8 * scale, "gradient entry {} is {}", i, g);
                }
            }
        }
    });
    quote_spanned! {sp=>
        #[cfg(test)]
        #[allow(non_snake_case, unused_imports, dead_code, clippy::all)]
        mod #modname {
            use super::*;

            fn __mpc_rand(seed: u64) -> f64 {
                let mut z = seed.wrapping_add(0x9E3779B97F4A7C15);
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
                z ^= z >> 31;
                (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            }

            #[test]
            fn prediction_matches_simulation() {
                // X = Ā x(0) + B̄ U (2.131) against x(k+1) = A x(k) + B u(k) (2.112).
                let (n, m, nh) = (#n, #m, #nh);
                let x0: [f64; #n] = ::core::array::from_fn(|i| __mpc_rand(i as u64));
                let u: [f64; #nh * #m] = ::core::array::from_fn(|i| __mpc_rand(1000 + i as u64));
                let mut x = x0;
                let mut k = 0usize;
                let first: usize = #first;
                while k <= nh {
                    if k >= first && k < first + nh {
                        let row = k - first;
                        for i in 0..n {
                            let mut p = 0.0;
                            for j in 0..n { p += #name::A_BAR[(row * n + i) * n + j] * x0[j]; }
                            for j in 0..nh * m { p += #name::B_BAR[(row * n + i) * nh * m + j] * u[j]; }
                            let tol = 1e-9 * (1.0 + x[i].abs());
                            assert!((p - x[i]).abs() <= tol, "x({})[{}]: condensed {} vs simulated {}", k, i, p, x[i]);
                        }
                    }
                    if k == nh { break; }
                    let mut next = [0.0f64; #n];
                    for i in 0..n {
                        for j in 0..n { next[i] += #name::A[i * n + j] * x[j]; }
                        for j in 0..m { next[i] += #name::B[i * m + j] * u[k * m + j]; }
                    }
                    x = next;
                    k += 1;
                }
            }

            #stationary
        }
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

/// A model whose Jacobians depend on struct-field parameters: the tables are computed when the
/// controller is constructed ([`mpc_runtime::controller::build_plain`], the same condensing
/// functions the compiler runs) and kept in the controller's own fixed-size arrays.
/// Supported: input, state and output bounds with `terminal = riccati | none` or `p = …`.
#[allow(clippy::too_many_arguments)]
fn emit_parametric(
    cx: &Ctxt,
    decl: &MpcDecl,
    item: &syn::ItemStruct,
    a_c: &[Vec<TokenStream>],
    b_c: &[Vec<TokenStream>],
    ts: f64,
    params: &[Ident],
    x_op: &[f64],
    u_op: &[f64],
) -> Option<TokenStream> {
    use crate::parse::mpc::Terminal;
    let n = a_c.len();
    let m = b_c.first().map_or(0, |r| r.len());
    if n == 0 || m == 0 || a_c.iter().any(|r| r.len() != n) || b_c.len() != n {
        cx.error_at(
            decl.span,
            "the linearised model has inconsistent sizes (compiler bug)",
        );
        return None;
    }
    let ts = match &decl.model {
        DeclModel::External { ts: Some(t) } => t.value,
        _ => ts,
    };
    if !(ts.is_finite() && ts > 0.0) {
        cx.error_at(decl.span, "`linear_mpc` on a continuous model needs its sample time: add `sample_time = …` (seconds)");
        return None;
    }
    let e = |v: &Option<pmpc::Spanned<Vec<f64>>>| v.as_ref().map(|s| s.expr.clone());
    let soft = decl.soft.as_ref().map(|s| s.expr.clone());
    let equality = (decl.terminal == Terminal::Equality)
        .then(|| decl.terminal_expr.clone())
        .flatten();
    let unsupported: Vec<(&str, bool, Option<syn::Expr>)> = vec![
        (
            "references (`x_ref`, `u_ref`, `y_ref`, `tracking`)",
            decl.tracking || decl.x_ref.is_some() || decl.u_ref.is_some() || decl.y_ref.is_some(),
            e(&decl.x_ref).or(e(&decl.u_ref)).or(e(&decl.y_ref)),
        ),
        (
            "`offset_free`",
            decl.offset_free.is_some(),
            decl.offset_free.clone(),
        ),
        ("soft constraints", decl.soft.is_some(), soft),
        (
            "`prestabilize`",
            decl.prestabilize.is_some(),
            decl.prestabilize.clone(),
        ),
        (
            "rate bounds",
            decl.du_min.is_some() || decl.du_max.is_some(),
            e(&decl.du_min).or(e(&decl.du_max)),
        ),
        (
            "`terminal = equality`",
            decl.terminal == Terminal::Equality,
            equality,
        ),
        (
            "`self_check` (its tables are only known at run time)",
            decl.self_check,
            None,
        ),
    ];
    for (what, used, at) in unsupported {
        if used {
            let p = params.first().map(|p| p.to_string()).unwrap_or_default();
            let msg = format!(
                "{what}: not supported yet on a model with struct-field parameters (`{p}`, …), whose QP is built at run time; supported there: input, state and output bounds with `terminal = riccati | none` or `p = [[…]]`"
            );
            match at {
                Some(x) => cx.error_spanned_by(x, msg),
                None => cx.error_at(decl.span, msg),
            }
        }
    }
    let (q, r, c, ny) = smpc::check_declaration(cx, decl, n, m)?;
    if cx.has_errors() {
        return None;
    }
    let nh = decl.horizon.value;
    let nz = nh * m;
    let no = mpc_runtime::qp::NO_BOUND;
    let list = |v: &Option<pmpc::Spanned<Vec<f64>>>, len: usize, d: f64| -> Vec<f64> {
        v.as_ref()
            .map(|s| s.value.clone())
            .filter(|x| x.len() == len)
            .unwrap_or_else(|| vec![d; len])
    };
    let has_x = decl.x_min.is_some() || decl.x_max.is_some();
    let has_y = c.is_some() && (decl.y_min.is_some() || decl.y_max.is_some());
    let (x_min, x_max) = if has_x {
        (list(&decl.x_min, n, -no), list(&decl.x_max, n, no))
    } else {
        (vec![], vec![])
    };
    let (y_min, y_max) = if has_y {
        (list(&decl.y_min, ny, -no), list(&decl.y_max, ny, no))
    } else {
        (vec![], vec![])
    };
    let u_min = list(&decl.u_min, m, -no);
    let u_max = list(&decl.u_max, m, no);
    let seed = decl.terminal == Terminal::None;
    let stages = if seed { nh - 1 } else { nh };
    let count = |lo: &[f64], hi: &[f64]| mpc_runtime::condense::count_bound_rows(lo, hi, stages);
    let m_in = count(&x_min, &x_max) + count(&y_min, &y_max);
    let bounds = u_min.iter().chain(&u_max).any(|b| b.abs() < no);
    let p_given = match &decl.terminal {
        Terminal::Given(p) => {
            if p.rows != n || p.cols != n {
                cx.error_at(decl.span, format!("P must be {n}×{n}"));
                return None;
            }
            Some(p.data.clone())
        }
        _ => None,
    };

    let name = &item.ident;
    let ctrl = controller_ident(item);
    let vis = &item.vis;
    let rows = |mat: &nalgebra::DMatrix<f64>| -> Vec<f64> {
        let mut v = Vec::new();
        for i in 0..mat.nrows() {
            for j in 0..mat.ncols() {
                v.push(mat[(i, j)]);
            }
        }
        v
    };
    let (nx_l, nu_l, nh_l, nz_l, min_l) = (usz(n), usz(m), usz(nh), usz(nz), usz(m_in));
    let lits = |v: &[f64]| {
        let items = v.iter().map(|x| lit_t(*x));
        quote!([#(#items),*])
    };
    let ac = a_c.iter().flatten();
    let bc = b_c.iter().flatten();
    let (q_t, r_t) = (lits(&rows(&q)), lits(&rows(&r)));
    let c_t = lits(&c.as_ref().map(&rows).unwrap_or_default());
    let (xmin_t, xmax_t, ymin_t, ymax_t) = (lits(&x_min), lits(&x_max), lits(&y_min), lits(&y_max));
    let (umin_t, umax_t) = (lits(&u_min), lits(&u_max));
    let (cx_len, xb_len, yb_len) = (
        usz(ny * n * usize::from(has_y)),
        usz(x_min.len()),
        usz(y_min.len()),
    );
    let ny_l = usz(if has_y { ny } else { 0 });
    let ts_t = lit_t(ts);
    let terminal = match (&decl.terminal, &p_given) {
        (_, Some(p)) => {
            let p = lits(p);
            quote!(::mpc::__private::controller::PlainTerminal::Given(&#p))
        }
        (Terminal::None, _) => quote!(::mpc::__private::controller::PlainTerminal::None),
        _ => quote!(::mpc::__private::controller::PlainTerminal::Riccati),
    };
    let absolute = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(u_op)
            .map(|(b, o)| if b.abs() < no { b + o } else { *b })
            .collect()
    };
    let (umin_abs, umax_abs) = (arr(&absolute(&u_min)), arr(&absolute(&u_max)));
    let (xop, uop) = (arr(x_op), arr(u_op));
    let bounds_tok = if bounds { quote!(true) } else { quote!(false) };
    let nb = if bounds { nz } else { 0 };
    let nb_l = usz(nb);
    let nzn = usz(nz * n);
    let param_list = params
        .iter()
        .map(|p| p.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let doc_ctrl = format!(
        "Receding-horizon controller generated by `#[linear_mpc]` for `{name}`, whose linearised model depends on its fields ({param_list}): the condensed QP (2.128)–(2.136) is built by `new` from the field values. {n} states, {m} inputs, horizon {nh}, {nz} QP variables, {m_in} inequality rows. Fixed-size arrays only: no heap."
    );
    let step_ty = format_ident!("{}Step", name, span = name.span());
    let max_iter_p = decl.max_iterations.map(|k| {
        let k = Literal::u32_unsuffixed(k);
        quote!(s.__mpc_settings.max_iter = #k;)
    });
    let out = quote! {
        #[doc = "Compile-time data of the MPC generated by `#[linear_mpc]` (tables are built at run time from the fields)."]
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            /// Horizon N (2.113).
            pub const HORIZON: usize = #nh_l;
            /// Number of QP decision variables N·m.
            pub const N_VAR: usize = #nz_l;
            /// Number of inequality rows W U ≤ v (2.118).
            pub const N_INEQ: usize = #min_l;
            /// Sizes of the QP (2.116)–(2.119).
            pub const QP_DIMS: ::mpc::__private::qp::QpDims = ::mpc::__private::qp::QpDims {
                n: #nz_l,
                m_eq: 0,
                m_in: #min_l,
                bounds: #bounds_tok,
            };
            /// Operating point x* of the linearisation: the model (2.112) is in δx = x − x*.
            pub const X_OP: [f64; #nx_l] = #xop;
            /// Operating input u* of the linearisation: the model is in δu = u − u*.
            pub const U_OP: [f64; #nu_l] = #uop;
            /// Input lower bounds (2.115); ±1e30 means none.
            pub const U_MIN: [f64; #nu_l] = #umin_abs;
            /// Input upper bounds (2.115).
            pub const U_MAX: [f64; #nu_l] = #umax_abs;
        }

        /// The result of one step of the generated controller.
        #vis type #step_ty<T = f64> = ::mpc::__private::controller::Step<T, #nu_l>;

        #[doc = #doc_ctrl]
        #[derive(Debug, Clone)]
        #vis struct #ctrl<T = f64> {
            __mpc_a: [T; #nx_l * #nx_l],
            __mpc_b: [T; #nx_l * #nu_l],
            __mpc_p: [T; #nx_l * #nx_l],
            __mpc_h: [T; #nz_l * #nz_l],
            __mpc_linv: [T; #nz_l * #nz_l],
            __mpc_f_p: [T; #nzn],
            __mpc_k_p: [T; #nzn],
            __mpc_w: [T; #min_l * #nz_l],
            __mpc_wk_p: [T; #min_l * #nx_l],
            __mpc_v_p: [T; #min_l * #nx_l],
            __mpc_v0: [T; #min_l],
            __mpc_lb: [T; #nb_l],
            __mpc_ub: [T; #nb_l],
            __mpc_umin: [T; #nu_l],
            __mpc_umax: [T; #nu_l],
            __mpc_work: [T; ::mpc::__private::qp::dense::work_len(#name::QP_DIMS)],
            __mpc_iwork: [usize; ::mpc::__private::qp::dense::iwork_len(#name::QP_DIMS)],
            __mpc_pv: [T; #nx_l],
            __mpc_f: [T; #nz_l],
            __mpc_v: [T; #min_l],
            __mpc_z_unc: [T; #nz_l],
            __mpc_z: [T; #nz_l],
            __mpc_wz: [T; #min_l],
            __mpc_wk0: [T; #min_l],
            __mpc_screen: [T; ::mpc::__private::qp::screen::work_len(#min_l, #nx_l)],
            __mpc_u_seq: [T; #nz_l],
            __mpc_x_prev: [T; #nx_l],
            __mpc_u_prev: [T; #nu_l],
            __mpc_have_prev: bool,
            __mpc_output_tracking: bool,
            __mpc_settings: ::mpc::__private::qp::QpSettings<T>,
        }

        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl<T: ::mpc::__private::Real> #ctrl<T> {
            /// Builds the controller for the model with these field values: zero-order hold,
            /// terminal weight, condensing (2.128)–(2.136), constraint rows (2.118), the factor of
            /// H and K = −H⁻¹F_x, all computed here without heap. Fails with
            /// `MpcError::Setup` when the values give no valid controller (e.g. H not positive
            /// definite, or no stabilising Riccati solution).
            pub fn new(model: &#name) -> ::core::result::Result<Self, ::mpc::__private::controller::MpcError> {
                let __mpc_model = model;
                let a_c: [T; #nx_l * #nx_l] = [#(#ac),*];
                let b_c: [T; #nx_l * #nu_l] = [#(#bc),*];
                let q: [T; #nx_l * #nx_l] = #q_t;
                let r: [T; #nu_l * #nu_l] = #r_t;
                let c: [T; #cx_len] = #c_t;
                let (x_min, x_max): ([T; #xb_len], [T; #xb_len]) = (#xmin_t, #xmax_t);
                let (y_min, y_max): ([T; #yb_len], [T; #yb_len]) = (#ymin_t, #ymax_t);
                let (u_min, u_max): ([T; #nu_l], [T; #nu_l]) = (#umin_t, #umax_t);
                let spec = ::mpc::__private::controller::PlainSpec {
                    nx: #nx_l,
                    nu: #nu_l,
                    horizon: #nh_l,
                    a_c: &a_c,
                    b_c: &b_c,
                    ts: #ts_t,
                    q: &q,
                    r: &r,
                    terminal: #terminal,
                    c: &c,
                    ny: #ny_l,
                    x_min: &x_min,
                    x_max: &x_max,
                    y_min: &y_min,
                    y_max: &y_max,
                    u_min: &u_min,
                    u_max: &u_max,
                };
                let z = T::zero();
                let mut s = Self {
                    __mpc_a: [z; #nx_l * #nx_l],
                    __mpc_b: [z; #nx_l * #nu_l],
                    __mpc_p: [z; #nx_l * #nx_l],
                    __mpc_h: [z; #nz_l * #nz_l],
                    __mpc_linv: [z; #nz_l * #nz_l],
                    __mpc_f_p: [z; #nzn],
                    __mpc_k_p: [z; #nzn],
                    __mpc_w: [z; #min_l * #nz_l],
                    __mpc_wk_p: [z; #min_l * #nx_l],
                    __mpc_v_p: [z; #min_l * #nx_l],
                    __mpc_v0: [z; #min_l],
                    __mpc_lb: [z; #nb_l],
                    __mpc_ub: [z; #nb_l],
                    __mpc_umin: u_min,
                    __mpc_umax: u_max,
                    __mpc_work: [z; ::mpc::__private::qp::dense::work_len(#name::QP_DIMS)],
                    __mpc_iwork: [0; ::mpc::__private::qp::dense::iwork_len(#name::QP_DIMS)],
                    __mpc_pv: [z; #nx_l],
                    __mpc_f: [z; #nz_l],
                    __mpc_v: [z; #min_l],
                    __mpc_z_unc: [z; #nz_l],
                    __mpc_z: [z; #nz_l],
                    __mpc_wz: [z; #min_l],
                    __mpc_wk0: [z; #min_l],
                    __mpc_screen: [z; ::mpc::__private::qp::screen::work_len(#min_l, #nx_l)],
                    __mpc_u_seq: [z; #nz_l],
                    __mpc_x_prev: [z; #nx_l],
                    __mpc_u_prev: [z; #nu_l],
                    __mpc_have_prev: false,
                    __mpc_output_tracking: false,
                    __mpc_settings: ::mpc::__private::qp::QpSettings::<T>::dense(),
                };
                #max_iter_p
                let mut lb = [z; #nz_l];
                let mut ub = [z; #nz_l];
                let mut work = [z; ::mpc::__private::controller::plain_work_len(#nx_l, #nu_l, #nh_l)];
                ::mpc::__private::controller::build_plain(
                    &spec,
                    &mut ::mpc::__private::controller::PlainTables {
                        a: &mut s.__mpc_a,
                        b: &mut s.__mpc_b,
                        p: &mut s.__mpc_p,
                        h: &mut s.__mpc_h,
                        linv: &mut s.__mpc_linv,
                        f_p: &mut s.__mpc_f_p,
                        k_p: &mut s.__mpc_k_p,
                        w: &mut s.__mpc_w,
                        wk_p: &mut s.__mpc_wk_p,
                        v_p: &mut s.__mpc_v_p,
                        v0: &mut s.__mpc_v0,
                        lb: &mut lb,
                        ub: &mut ub,
                    },
                    &mut work,
                )?;
                let nb = s.__mpc_lb.len();
                s.__mpc_lb.copy_from_slice(&lb[..nb]);
                s.__mpc_ub.copy_from_slice(&ub[..nb]);
                // The ball screen of the unconstrained optimum K x (W k0 = 0 here).
                ::mpc::__private::qp::screen::Screen::new(
                    &s.__mpc_wk_p,
                    &s.__mpc_wk0,
                    &s.__mpc_v_p,
                    &s.__mpc_v0,
                    #nx_l,
                    &mut s.__mpc_screen,
                );
                ::core::result::Result::Ok(s)
            }

            /// The discrete model (A, B) (2.112) computed for these parameters (row-major).
            pub fn model(&self) -> (&[T; #nx_l * #nx_l], &[T; #nx_l * #nu_l]) {
                (&self.__mpc_a, &self.__mpc_b)
            }

            /// The QP Hessian H (2.135) computed for these parameters (row-major).
            pub fn hessian(&self) -> &[T; #nz_l * #nz_l] {
                &self.__mpc_h
            }

            /// One receding-horizon step (2.113)–(2.114) from the measured (absolute) state `x`:
            /// solves the condensed QP warm-started from the previous active set and returns the
            /// absolute input u(k+0), the sequence U, the status and the iterations. A
            /// non-finite state is an error before any solve; when the QP is not solved, `u` is
            /// the unconstrained optimum clipped to the input bounds.
            pub fn step(&mut self, x: &[T; #nx_l]) -> ::core::result::Result<#step_ty<T>, ::mpc::__private::controller::MpcError> {
                let mut dx = *x;
                for (i, v) in dx.iter_mut().enumerate() {
                    *v -= T::lit(#name::X_OP[i]);
                }
                let data = ::mpc::__private::controller::MpcData {
                    nx: #nx_l,
                    nu: #nu_l,
                    horizon: #nh_l,
                    np: #nx_l,
                    dims: #name::QP_DIMS,
                    layout: ::mpc::__private::controller::Layout { x_ref: None, u_ref: None, dist: None, u_prev: None },
                    linv: &self.__mpc_linv,
                    f_p: &self.__mpc_f_p,
                    f0: &[],
                    k_p: &self.__mpc_k_p,
                    k0: &[],
                    w: &self.__mpc_w,
                    wk_p: &self.__mpc_wk_p,
                    wk0: &self.__mpc_wk0,
                    v_p: &self.__mpc_v_p,
                    v0: &self.__mpc_v0,
                    g: &[],
                    q_p: &[],
                    q0: &[],
                    lb: &self.__mpc_lb,
                    ub: &self.__mpc_ub,
                    t_z: &[],
                    t_p: &[],
                    u_min: &self.__mpc_umin,
                    u_max: &self.__mpc_umax,
                    du_min: &[],
                    du_max: &[],
                    a: &[],
                    b: &[],
                    l_obs: &[],
                    ny: 0,
                    m_target: &[],
                };
                let mut st = ::mpc::__private::controller::MpcState {
                    work: &mut self.__mpc_work,
                    iwork: &mut self.__mpc_iwork,
                    p: &mut self.__mpc_pv,
                    f: &mut self.__mpc_f,
                    v: &mut self.__mpc_v,
                    q: &mut [],
                    z_unc: &mut self.__mpc_z_unc,
                    z: &mut self.__mpc_z,
                    wz: &mut self.__mpc_wz,
                    u_seq: &mut self.__mpc_u_seq,
                    x_ref: &mut [],
                    u_ref: &mut [],
                    y_ref: &mut [],
                    d_hat: &mut [],
                    x_prev: &mut self.__mpc_x_prev,
                    u_prev: &mut self.__mpc_u_prev,
                    have_prev: &mut self.__mpc_have_prev,
                    output_tracking: &mut self.__mpc_output_tracking,
                    screen: &mut self.__mpc_screen,
                };
                let (status, iterations, max_slack) = ::mpc::__private::controller::step(&data, &self.__mpc_settings, &mut st, &dx)?;
                let mut u = [T::zero(); #nu_l];
                u.copy_from_slice(&self.__mpc_u_seq[..#nu_l]);
                for (v, o) in u.iter_mut().zip(#name::U_OP.iter()) {
                    *v += T::lit(*o);
                }
                ::core::result::Result::Ok(::mpc::__private::controller::Step { u, status, iterations, max_slack })
            }

            /// The optimal (absolute) input sequence U = [u(k+0); …; u(k+N−1)] (2.114) of the
            /// last step (the fallback sequence when it was not solved; u* before the first).
            pub fn u_seq(&self) -> [T; #nz_l] {
                let mut u_seq = self.__mpc_u_seq;
                for chunk in u_seq.chunks_exact_mut(#nu_l) {
                    for (v, o) in chunk.iter_mut().zip(#name::U_OP.iter()) {
                        *v += T::lit(*o);
                    }
                }
                u_seq
            }

            /// Forgets the history: the warm-start active set and the previous input.
            pub fn reset(&mut self) {
                self.__mpc_iwork = [0; ::mpc::__private::qp::dense::iwork_len(#name::QP_DIMS)];
                self.__mpc_have_prev = false;
            }

            /// The QP solver settings (iteration limit, tolerances, warm start).
            pub fn settings_mut(&mut self) -> &mut ::mpc::__private::qp::QpSettings<T> {
                &mut self.__mpc_settings
            }
        }
    };
    Some(out)
}

/// What the emitted `InPlace::init_in_place` writes (see [`init_in_place_tokens`]).
struct InPlaceParts<'a> {
    name: &'a Ident,
    ctrl: &'a Ident,
    fixed_bound: Option<TokenStream>,
    max_iter: Option<TokenStream>,
    /// Writes `__mpc_fixed` through the slot pointer `p` (fixed path only).
    z_off_write: Option<TokenStream>,
    /// Initial x_r, u_r, y_r (as `T` expressions).
    refs: [Vec<TokenStream>; 3],
    out_track0: bool,
    /// Run on `__mpc_s: &mut Self` once every field is written (screen, references).
    after: TokenStream,
}

/// `unsafe impl InPlace` of the controller (`controller::place`): every field written once
/// through its raw pointer into the caller's slot — arrays element by element — so no copy
/// of the controller is built anywhere else (a controller at horizon 500 is 4 MB).
fn init_in_place_tokens(ip: &InPlaceParts<'_>) -> TokenStream {
    let (name, ctrl, fixed_bound, max_iter) = (ip.name, ip.ctrl, &ip.fixed_bound, &ip.max_iter);
    let (z_off_write, after) = (&ip.z_off_write, &ip.after);
    let [x_ref0, u_ref0, y_ref0] = &ip.refs;
    let out_track0 = ip.out_track0;
    let zeroed = [
        "__mpc_p",
        "__mpc_f",
        "__mpc_v",
        "__mpc_q",
        "__mpc_z_unc",
        "__mpc_z",
        "__mpc_wz",
        "__mpc_screen",
        "__mpc_u_seq",
        "__mpc_d_hat",
        "__mpc_x_prev",
        "__mpc_u_prev",
        "__mpc_work",
    ]
    .map(|f| format_ident!("{}", f));
    quote! {
        #[allow(unsafe_code)]
        // SAFETY: `init_in_place` writes every field of the slot (below), as `InPlace` requires.
        unsafe impl<T: ::mpc::__private::Real> ::mpc::__private::controller::place::InPlace for #ctrl<T>
        where
            #name: ::mpc::__private::controller::Tables<T>,
            #fixed_bound
        {
            #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
            fn init_in_place(slot: &mut ::core::mem::MaybeUninit<Self>) -> &mut Self {
                #[allow(unused_mut)]
                let mut settings = ::mpc::__private::qp::QpSettings::<T>::dense();
                #max_iter
                let p = slot.as_mut_ptr();
                // SAFETY: `p` is the slot's (valid, aligned) pointer; each field is written
                // exactly once through `addr_of_mut!` (no reference to uninitialised memory
                // is formed), and after the last write every field of `Self` is initialised.
                let __mpc_s = unsafe {
                    #(::mpc::__private::controller::place::fill(::core::ptr::addr_of_mut!((*p).#zeroed), T::zero());)*
                    ::mpc::__private::controller::place::fill(::core::ptr::addr_of_mut!((*p).__mpc_iwork), 0usize);
                    #z_off_write
                    ::core::ptr::addr_of_mut!((*p).__mpc_x_ref).write([#(#x_ref0),*]);
                    ::core::ptr::addr_of_mut!((*p).__mpc_u_ref).write([#(#u_ref0),*]);
                    ::core::ptr::addr_of_mut!((*p).__mpc_y_ref).write([#(#y_ref0),*]);
                    ::core::ptr::addr_of_mut!((*p).__mpc_have_prev).write(false);
                    ::core::ptr::addr_of_mut!((*p).__mpc_output_tracking).write(#out_track0);
                    ::core::ptr::addr_of_mut!((*p).__mpc_settings).write(settings);
                    slot.assume_init_mut()
                };
                #after
                __mpc_s
            }
        }
    }
}

/// Bytes of the `f64` controller `emit_with` declares (its fields; `SIZE_BYTES` is exact).
fn controller_bytes(s: &MpcSynth, fixed_rows: Option<usize>) -> usize {
    use mpc_runtime::qp::{QpDims, dense};
    let dims = QpDims {
        n: s.nz,
        m_eq: s.m_eq,
        m_in: s.m_in,
        bounds: s.bounds,
    };
    let (n, m, nh) = (s.n, s.m, s.horizon);
    let screen = match fixed_rows {
        Some(_) => 0,
        None => mpc_runtime::qp::screen::work_len(s.m_in, s.np),
    };
    let fixed = fixed_rows.map_or(0, |mi| s.nz + 2 * mi + 2 * n + 3);
    let nd = if s.offset_free { m } else { 0 };
    let words = dense::work_len(dims)
        + dense::iwork_len(dims)
        + s.np
        + 3 * s.nz
        + 2 * s.m_in
        + s.m_eq
        + screen
        + nh * m
        + fixed
        + 2 * n
        + 2 * m
        + s.ny
        + nd
        + 8;
    8 * words
}

/// The compile-time warning for a controller above `place::LARGE_BYTES` (proc-macro warnings
/// are not stable: the use of a `#[deprecated]` constant, spanned on the user's `horizon`).
/// Silenced by `allow_large = true`.
fn large_warning(
    decl: &MpcDecl,
    s: &MpcSynth,
    ctrl: &Ident,
    fixed_rows: Option<usize>,
) -> Option<TokenStream> {
    use syn::spanned::Spanned as _;
    let bytes = controller_bytes(s, fixed_rows);
    if decl.allow_large || bytes <= mpc_runtime::controller::place::LARGE_BYTES {
        return None;
    }
    let note = format!(
        "`{ctrl}` takes about {:.1} MB in f64 (`{ctrl}::<f64>::SIZE_BYTES`), more than \
         1 MiB (`mpc::controller::place::LARGE_BYTES`): `{ctrl}::new()` builds it on the \
         stack, which overflows a thread's stack (2 MiB for `std::thread`). Build it in place \
         with `{ctrl}::<f64>::new_boxed()` (trait `mpc::controller::place::InPlace`) or \
         `{ctrl}::init_in_place` into a `static` or caller storage; `allow_large = true` \
         silences this warning",
        bytes as f64 / 1e6
    );
    let span = decl.horizon.expr.span();
    let id = Ident::new("large_controller", Span::mixed_site().located_at(span));
    Some(quote_spanned! {span=>
        const _: () = {
            #[deprecated(note = #note)]
            #[allow(non_upper_case_globals)]
            const #id: () = ();
            #id
        };
    })
}

/// The tables of one controller as emitted: each distinct table once (a later identical one,
/// e.g. K and K_P without references, refers to the first), and the two large public tables
/// that the step never reads — H, symmetric, and B̄, block lower-triangular Toeplitz (2.132)
/// — from their independent entries, expanded by a `const fn` only if the user's code reads
/// them (associated consts are evaluated lazily). At horizon 1000 that is 1.5 of H's and B̄'s
/// 3 million literals fewer for rustc to parse and lower.
struct TableSet<'a> {
    name: &'a Ident,
    n: usize,
    m: usize,
    horizon: usize,
    seen: std::collections::HashMap<Vec<u64>, Ident>,
}

/// Tables smaller than this are always plain literals.
const PACK_MIN: usize = 1024;

impl<'a> TableSet<'a> {
    fn new(name: &'a Ident, n: usize, m: usize, horizon: usize) -> Self {
        TableSet {
            name,
            n,
            m,
            horizon,
            seen: Default::default(),
        }
    }

    /// The initialiser of the table const `id` with entries `v`.
    fn init(&mut self, id: &Ident, v: &[f64]) -> TokenStream {
        let name = self.name;
        let key: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
        if let Some(first) = self.seen.get(&key) {
            return quote!(#name::#first);
        }
        self.seen.insert(key, id.clone());
        let packed = if v.len() < PACK_MIN {
            None
        } else if id == "H" {
            symmetric_upper(v)
        } else if id == "B_BAR" {
            self.toeplitz_column(v)
        } else {
            None
        };
        match packed {
            Some((f, data, dims)) => {
                let data = arr(&data);
                let dims = dims.iter().map(|d| usz(*d));
                quote!(::mpc::__private::controller::tables::#f(&#data, #(#dims),*))
            }
            None => arr(v),
        }
    }

    /// B̄ (N·n × N·m) from its first block column when block (i, j) = block (i − j, 0) for
    /// i ≥ j and 0 above (checked exactly).
    fn toeplitz_column(&self, v: &[f64]) -> Option<(Ident, Vec<f64>, Vec<usize>)> {
        let (n, m, nh) = (self.n, self.m, self.horizon);
        let cols = nh * m;
        if v.len() != nh * n * cols {
            return None;
        }
        let at = |r: usize, c: usize| v[r * cols + c];
        for i in 0..nh {
            for j in 0..nh {
                for r in 0..n {
                    for c in 0..m {
                        let want = if i >= j { at((i - j) * n + r, c) } else { 0.0 };
                        if at(i * n + r, j * m + c).to_bits() != want.to_bits() {
                            return None;
                        }
                    }
                }
            }
        }
        let col: Vec<f64> = (0..nh * n)
            .flat_map(|r| (0..m).map(move |c| (r, c)))
            .map(|(r, c)| at(r, c))
            .collect();
        Some((format_ident!("block_toeplitz"), col, vec![n, m, nh]))
    }
}

/// A square, exactly symmetric table from its upper triangle (row by row).
fn symmetric_upper(v: &[f64]) -> Option<(Ident, Vec<f64>, Vec<usize>)> {
    let k = (v.len() as f64).sqrt().round() as usize;
    if k * k != v.len() {
        return None;
    }
    let mut up = Vec::with_capacity(k * (k + 1) / 2);
    for i in 0..k {
        for j in i..k {
            if v[i * k + j].to_bits() != v[j * k + i].to_bits() {
                return None;
            }
            up.push(v[i * k + j]);
        }
    }
    Some((format_ident!("symmetric"), up, vec![k]))
}
