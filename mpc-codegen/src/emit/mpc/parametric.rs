//! The controller of a model whose Jacobians depend on struct-field parameters: the tables
//! are computed when the controller is constructed ([`mpc_runtime::controller::build_plain`],
//! the same condensing functions the compiler runs) and kept in the controller's own
//! fixed-size arrays. Supported: input, state and output bounds with
//! `terminal = riccati | none` or `p = …` (checked by [`crate::synth::check`]).

use super::{arr, controller_ident, lit_t, usz};
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{MpcDecl, Spanned, Terminal};
use crate::synth::{check, discretize, mpc as smpc};
use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

/// The linearised model as emitted code, with its operating point.
pub struct ParamModel<'a> {
    /// ∂f/∂x entries as code.
    pub a_c: &'a [Vec<TokenStream>],
    /// ∂(f + g u)/∂u entries as code.
    pub b_c: &'a [Vec<TokenStream>],
    /// The model's own sample time, if any (the attribute's wins).
    pub ts: Option<f64>,
    /// The struct fields the entries depend on.
    pub params: &'a [Ident],
    /// Operating point x*.
    pub x_op: &'a [f64],
    /// Operating input u*.
    pub u_op: &'a [f64],
}

/// The numbers of a parametric controller, checked and computed once.
struct Plan<'a> {
    model: &'a ParamModel<'a>,
    name: &'a Ident,
    ctrl: Ident,
    vis: &'a syn::Visibility,
    step_ty: Ident,
    n: usize,
    m: usize,
    nh: usize,
    nz: usize,
    m_in: usize,
    ny: usize,
    has_y: bool,
    bounds: bool,
    ts: f64,
    q: Vec<f64>,
    r: Vec<f64>,
    c: Vec<f64>,
    x_min: Vec<f64>,
    x_max: Vec<f64>,
    y_min: Vec<f64>,
    y_max: Vec<f64>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    terminal: PlainTerminal,
    max_iterations: Option<u32>,
}

/// The terminal weight a parametric controller computes.
enum PlainTerminal {
    Riccati,
    None,
    Given(Vec<f64>),
}

fn rows(mat: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::new();
    for i in 0..mat.nrows() {
        for j in 0..mat.ncols() {
            v.push(mat[(i, j)]);
        }
    }
    v
}

/// `[T::lit(…), …]`.
fn lits(v: &[f64]) -> TokenStream {
    let items = v.iter().map(|x| lit_t(*x));
    quote!([#(#items),*])
}

/// Emits the parametric controller for `decl` (already in deviations from the operating point).
pub fn emit(
    cx: &Ctxt,
    decl: &MpcDecl,
    item: &syn::ItemStruct,
    model: &ParamModel<'_>,
) -> Option<TokenStream> {
    let p = plan(cx, decl, item, model)?;
    let consts = consts_impl(&p);
    let (vis, step_ty, nu_l) = (p.vis, &p.step_ty, usz(p.m));
    let strukt = struct_decl(&p);
    let new = new_fn(&p);
    let step = step_fn(&p);
    let rest = accessors(&p);
    let ctrl = &p.ctrl;
    let public = quote! {
        #consts

        /// The result of one step of the generated controller.
        #vis type #step_ty<T = f64> = ::mpc::__private::controller::Step<T, #nu_l>;

        #strukt
    };
    let impls = crate::emit::private_impls(quote! {
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl<T: __mpc::Real> #ctrl<T> {
            #new
            #step
            #rest
        }
    });
    Some(quote!(#public #impls))
}

/// Checks the declaration against the model and computes the plan.
fn plan<'a>(
    cx: &Ctxt,
    decl: &MpcDecl,
    item: &'a syn::ItemStruct,
    model: &'a ParamModel<'a>,
) -> Option<Plan<'a>> {
    let (n, m) = check::parametric_sizes(cx, decl, model.a_c, model.b_c)?;
    let ts = discretize::sample_time(cx, decl, model.ts)?;
    check::parametric_options(cx, decl, model.params);
    let (q, r, c, ny) = smpc::check_declaration(cx, decl, n, m)?;
    if cx.has_errors() {
        return None;
    }
    let nh = decl.horizon.value;
    let no = mpc_runtime::qp::NO_BOUND;
    let list = |v: &Option<Spanned<Vec<f64>>>, len: usize, d: f64| -> Vec<f64> {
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
    let terminal = match &decl.terminal {
        Terminal::Given(p) => {
            if p.rows != n || p.cols != n {
                cx.error_at(decl.span, format!("P must be {n}×{n}"));
                return None;
            }
            PlainTerminal::Given(p.data.clone())
        }
        Terminal::None => PlainTerminal::None,
        _ => PlainTerminal::Riccati,
    };
    let name = &item.ident;
    Some(Plan {
        model,
        name,
        ctrl: controller_ident(item),
        vis: &item.vis,
        step_ty: format_ident!("{}Step", name, span = name.span()),
        n,
        m,
        nh,
        nz: nh * m,
        m_in,
        ny,
        has_y,
        bounds,
        ts,
        q: rows(&q),
        r: rows(&r),
        c: c.as_ref().map(rows).unwrap_or_default(),
        x_min,
        x_max,
        y_min,
        y_max,
        u_min,
        u_max,
        terminal,
        max_iterations: decl.max_iterations,
    })
}

/// `impl Plant { HORIZON, N_VAR, N_INEQ, QP_DIMS, X_OP, U_OP, U_MIN, U_MAX }`.
fn consts_impl(p: &Plan<'_>) -> TokenStream {
    let no = mpc_runtime::qp::NO_BOUND;
    let absolute = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(p.model.u_op)
            .map(|(b, o)| if b.abs() < no { b + o } else { *b })
            .collect()
    };
    let (umin_abs, umax_abs) = (arr(&absolute(&p.u_min)), arr(&absolute(&p.u_max)));
    let (xop, uop) = (arr(p.model.x_op), arr(p.model.u_op));
    let bounds_tok = if p.bounds {
        quote!(true)
    } else {
        quote!(false)
    };
    let (name, nx_l, nu_l, nh_l) = (p.name, usz(p.n), usz(p.m), usz(p.nh));
    let (nz_l, min_l) = (usz(p.nz), usz(p.m_in));
    quote! {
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
    }
}

/// The literal sizes the controller's fields use.
struct Lens {
    nx: Literal,
    nu: Literal,
    nz: Literal,
    min: Literal,
    nb: Literal,
    nzn: Literal,
}

fn lens(p: &Plan<'_>) -> Lens {
    Lens {
        nx: usz(p.n),
        nu: usz(p.m),
        nz: usz(p.nz),
        min: usz(p.m_in),
        nb: usz(if p.bounds { p.nz } else { 0 }),
        nzn: usz(p.nz * p.n),
    }
}

/// The controller struct: the tables built by `new`, then the solver's workspace.
fn struct_decl(p: &Plan<'_>) -> TokenStream {
    let Lens {
        nx: nx_l,
        nu: nu_l,
        nz: nz_l,
        min: min_l,
        nb: nb_l,
        nzn,
    } = lens(p);
    let (name, ctrl, vis) = (p.name, &p.ctrl, p.vis);
    let param_list = p
        .model
        .params
        .iter()
        .map(|p| p.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let (n, m, nh, nz, m_in) = (p.n, p.m, p.nh, p.nz, p.m_in);
    let doc_ctrl = format!(
        "Receding-horizon controller generated by `#[linear_mpc]` for `{name}`, whose linearised model depends on its fields ({param_list}): the condensed QP (2.128)–(2.136) is built by `new` from the field values. {n} states, {m} inputs, horizon {nh}, {nz} QP variables, {m_in} inequality rows. Fixed-size arrays only: no heap."
    );
    quote! {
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
            __mpc_wk0: [T; #min_l],
            // p = x(0) (np = n), no equalities, references or observer.
            __mpc_ws: ::mpc::__private::controller::Workspace<
                T, #nx_l, #nu_l, 0, 0, #nx_l, #nz_l, #nz_l, #min_l, 0,
                { ::mpc::__private::qp::dense::work_len(#name::QP_DIMS) },
                { ::mpc::__private::qp::dense::iwork_len(#name::QP_DIMS) },
                { ::mpc::__private::qp::screen::work_len(#min_l, #nx_l) },
            >,
            __mpc_settings: ::mpc::__private::qp::QpSettings<T>,
        }
    }
}

/// The `PlainSpec` of `build_plain`, bound as `spec` (with its arrays as locals).
fn spec_tokens(p: &Plan<'_>) -> TokenStream {
    let (nx_l, nu_l, nh_l) = (usz(p.n), usz(p.m), usz(p.nh));
    let ac = p.model.a_c.iter().flatten();
    let bc = p.model.b_c.iter().flatten();
    let (q_t, r_t, c_t) = (lits(&p.q), lits(&p.r), lits(&p.c));
    let (xmin_t, xmax_t) = (lits(&p.x_min), lits(&p.x_max));
    let (ymin_t, ymax_t) = (lits(&p.y_min), lits(&p.y_max));
    let (umin_t, umax_t) = (lits(&p.u_min), lits(&p.u_max));
    let (cx_len, xb_len, yb_len) = (
        usz(p.ny * p.n * usize::from(p.has_y)),
        usz(p.x_min.len()),
        usz(p.y_min.len()),
    );
    let ny_l = usz(if p.has_y { p.ny } else { 0 });
    let ts_t = lit_t(p.ts);
    let terminal = match &p.terminal {
        PlainTerminal::Given(pm) => {
            let pm = lits(pm);
            quote!(__mpc::controller::PlainTerminal::Given(&#pm))
        }
        PlainTerminal::None => quote!(__mpc::controller::PlainTerminal::None),
        PlainTerminal::Riccati => quote!(__mpc::controller::PlainTerminal::Riccati),
    };
    quote! {
        let a_c: [T; #nx_l * #nx_l] = [#(#ac),*];
        let b_c: [T; #nx_l * #nu_l] = [#(#bc),*];
        let q: [T; #nx_l * #nx_l] = #q_t;
        let r: [T; #nu_l * #nu_l] = #r_t;
        let c: [T; #cx_len] = #c_t;
        let (x_min, x_max): ([T; #xb_len], [T; #xb_len]) = (#xmin_t, #xmax_t);
        let (y_min, y_max): ([T; #yb_len], [T; #yb_len]) = (#ymin_t, #ymax_t);
        let (u_min, u_max): ([T; #nu_l], [T; #nu_l]) = (#umin_t, #umax_t);
        let spec = __mpc::controller::PlainSpec {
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
    }
}

/// `new(model)`: the spec from the field values, the zeroed controller, `build_plain`.
fn new_fn(p: &Plan<'_>) -> TokenStream {
    let Lens {
        nx: nx_l,
        nu: nu_l,
        nz: nz_l,
        min: min_l,
        nb: nb_l,
        nzn,
    } = lens(p);
    let (name, nh_l) = (p.name, usz(p.nh));
    let spec = spec_tokens(p);
    let max_iter_p = p.max_iterations.map(|k| {
        let k = Literal::u32_unsuffixed(k);
        quote!(s.__mpc_settings.max_iter = #k;)
    });
    quote! {
        /// Builds the controller for the model with these field values: zero-order hold,
        /// terminal weight, condensing (2.128)–(2.136), constraint rows (2.118), the factor of
        /// H and K = −H⁻¹F_x, all computed here without heap. Fails with
        /// `MpcError::Setup` when the values give no valid controller (e.g. H not positive
        /// definite, or no stabilising Riccati solution).
        pub fn new(model: &#name) -> ::core::result::Result<Self, __mpc::controller::MpcError> {
            let __mpc_model = model;
            #spec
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
                __mpc_wk0: [z; #min_l],
                __mpc_ws: __mpc::controller::Workspace::zeroed(),
                __mpc_settings: __mpc::qp::QpSettings::<T>::dense(),
            };
            #max_iter_p
            let mut lb = [z; #nz_l];
            let mut ub = [z; #nz_l];
            let mut work = [z; __mpc::controller::plain_work_len(#nx_l, #nu_l, #nh_l)];
            __mpc::controller::build_plain(
                &spec,
                &mut __mpc::controller::PlainTables {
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
            __mpc::qp::screen::Screen::new(
                &s.__mpc_wk_p,
                &s.__mpc_wk0,
                &s.__mpc_v_p,
                &s.__mpc_v0,
                #nx_l,
                &mut s.__mpc_ws.screen,
            );
            ::core::result::Result::Ok(s)
        }
    }
}

/// The run-time tables of `self` as `MpcData` (no references, equalities, prestabilisation,
/// rate bounds or observer).
fn data_expr(p: &Plan<'_>) -> TokenStream {
    let (name, ctl) = (p.name, quote!(__mpc::controller));
    let (nx_l, nu_l, nh_l) = (usz(p.n), usz(p.m), usz(p.nh));
    let some = |present: bool, t: TokenStream| {
        if present {
            quote!(::core::option::Option::Some(#t))
        } else {
            quote!(::core::option::Option::None)
        }
    };
    let ineq = some(
        p.m_in > 0,
        quote!(#ctl::Inequality {
            w: &self.__mpc_w,
            wk_p: &self.__mpc_wk_p,
            wk0: &self.__mpc_wk0,
            v_p: &self.__mpc_v_p,
            v0: &self.__mpc_v0,
        }),
    );
    let bounds = some(
        p.bounds,
        quote!(#ctl::Bounds { lb: &self.__mpc_lb, ub: &self.__mpc_ub }),
    );
    quote! {
        #ctl::MpcData {
            nx: #nx_l,
            nu: #nu_l,
            horizon: #nh_l,
            np: #nx_l,
            dims: #name::QP_DIMS,
            layout: #ctl::Layout { x_ref: None, u_ref: None, dist: None, u_prev: None },
            cost: #ctl::Cost {
                linv: &self.__mpc_linv,
                f_p: &self.__mpc_f_p,
                f0: None,
                k_p: &self.__mpc_k_p,
                k0: None,
            },
            ineq: #ineq,
            eq: None,
            bounds: #bounds,
            prestab: None,
            limits: #ctl::InputLimits { u_min: &self.__mpc_umin, u_max: &self.__mpc_umax, rate: None },
            disturbance: None,
            target: None,
            prune: None,
        }
    }
}

/// `model()`, `hessian()` and `step(x)`: the run-time tables as `MpcData`, the workspace as
/// `MpcState`, in deviations from the operating point.
fn step_fn(p: &Plan<'_>) -> TokenStream {
    let (name, step_ty) = (p.name, &p.step_ty);
    let data = data_expr(p);
    let (nx_l, nu_l, nz_l) = (usz(p.n), usz(p.m), usz(p.nz));
    quote! {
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
        pub fn step(&mut self, x: &[T; #nx_l]) -> ::core::result::Result<#step_ty<T>, __mpc::controller::MpcError> {
            let mut dx = *x;
            for (i, v) in dx.iter_mut().enumerate() {
                *v -= T::lit(#name::X_OP[i]);
            }
            let data = #data;
            let mut st = self.__mpc_ws.state();
            // No references: the runtime sees none (a step that does not finish then tries
            // no input-reference tail for the shifted plan).
            (st.x_ref, st.u_ref) = (&mut [], &mut []);
            let info = __mpc::controller::step(&data, &self.__mpc_settings, &mut st, &dx)?;
            let mut u = [T::zero(); #nu_l];
            u.copy_from_slice(&self.__mpc_ws.u_seq[..#nu_l]);
            for (v, o) in u.iter_mut().zip(#name::U_OP.iter()) {
                *v += T::lit(*o);
            }
            ::core::result::Result::Ok(__mpc::controller::Step {
                u,
                status: info.status,
                iterations: info.iterations,
                max_slack: info.max_slack,
            })
        }
    }
}

/// `u_seq()`, `reset()`, `settings_mut()`.
fn accessors(p: &Plan<'_>) -> TokenStream {
    let (name, nu_l, nz_l) = (p.name, usz(p.m), usz(p.nz));
    quote! {
        /// The optimal (absolute) input sequence U = [u(k+0); …; u(k+N−1)] (2.114) of the
        /// last step (the fallback sequence when it was not solved; u* before the first).
        pub fn u_seq(&self) -> [T; #nz_l] {
            let mut u_seq = self.__mpc_ws.u_seq;
            for chunk in u_seq.chunks_exact_mut(#nu_l) {
                for (v, o) in chunk.iter_mut().zip(#name::U_OP.iter()) {
                    *v += T::lit(*o);
                }
            }
            u_seq
        }

        /// Forgets the history: the warm-start active set and the previous input.
        pub fn reset(&mut self) {
            self.__mpc_ws.reset();
        }

        /// The QP solver settings (iteration limit, tolerances, warm start).
        pub fn settings_mut(&mut self) -> &mut __mpc::qp::QpSettings<T> {
            &mut self.__mpc_settings
        }
    }
}
