//! Emission of `#[nonlinear_mpc]`: the model's F(x, u) = f(x) + g(x)u and its exact Jacobians
//! as an `impl NmpcModel<T>` (straight-line code, every shared subterm bound once), the fixed
//! data as `pub const`s on the struct, and `<Struct>Nmpc<T = f64>`, whose methods run the SQP
//! of `mpc_runtime::controller::nonlinear` on fixed-size arrays.

use crate::analyse::lie::Analysis;
use crate::emit::model::hygienic;
use crate::expr::{EmitOptions, ExprId};
use crate::parse::model::ModelDecl;
use crate::synth::nonlinear_mpc::NmpcData;
use mpc_runtime::qp::NO_BOUND;
use proc_macro2::{Literal, Span, TokenStream};
use quote::{format_ident, quote};
use std::collections::BTreeSet;

/// `quote!` with every token at `Span::mixed_site()`: the emitted locals are hygienic.
macro_rules! q {
    ($($t:tt)*) => { quote::quote_spanned!(Span::mixed_site()=> $($t)*) };
}

fn n(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

fn flat(v: &[f64]) -> TokenStream {
    let items = v.iter().map(|x| Literal::f64_suffixed(*x));
    quote!([#(#items),*])
}

/// The problem as the documentation states it (the controller's rustdoc and the macro docs).
pub fn description(d: &NmpcData) -> Vec<String> {
    vec![
        "Nonlinear MPC by SQP with a Gauss–Newton Hessian on the declared model:".into(),
        String::new(),
        "```text".into(),
        "    min Σ_{k=0}^{N−1} [(x_k − x_r)ᵀQ(x_k − x_r) + (u_k − u_r)ᵀR(u_k − u_r)] + (x_N − x_r)ᵀP(x_N − x_r)".into(),
        "    s.t. x_0 = x(t), x_{k+1} = Φ(x_k, u_k) (explicit RK4 of ẋ = f(x) + g(x)u over the sample time with M".into(),
        "    equal substeps, u held), u_min ≤ u_k ≤ u_max, x_min ≤ x_k ≤ x_max for k = 1..N (soft optional),".into(),
        "    du_min ≤ u_k − u_{k−1} ≤ du_max for k = 0..N−1 (u_{−1}: the input applied last; optional).".into(),
        "```".into(),
        String::new(),
        "Soft state bounds add one slack ε_b ≥ 0 per bound row b, shared by the stages: \
         s·x_k[i] − s·bound ≤ ε_b, and ρ ε_b + w ε_b² to the objective (an exact penalty when ρ \
         exceeds the multipliers)."
            .into(),
        String::new(),
        format!(
            "Here N = {}, T_s = {} s, M = {}, Q = diag{:?}, R = diag{:?}, P = {}, u ∈ [{:?}, {:?}], {} state-bound rows per stage ({}), u_k − u_{{k−1}} ∈ [{:?}, {:?}].",
            d.horizon, d.ts, d.substeps, d.q, d.r, d.p_source, d.u_min, d.u_max, d.xb.len(),
            match d.soft {
                Some((rho, w)) => format!("soft, ρ = {rho}, w = {w}"),
                None => "hard".into(),
            },
            d.du_min, d.du_max
        ),
        String::new(),
        "`step` is one real-time iteration (Diehl 2005): `prepare` (shift the previous solution, predict x̄_0, \
         linearise Φ with its exact sensitivities, condense into the dense QP in U and factor H) before x(t) is known, \
         then `feedback(x)` (the QP's linear term and right-hand sides for x(t), solve, apply u_0). `solve` iterates \
         to convergence with a line search."
            .into(),
    ]
}

/// Bindings of the states, inputs and parameters the roots use, the CSE lets and the roots.
fn body(decl: &ModelDecl, an: &Analysis, roots: &[ExprId]) -> (TokenStream, Vec<TokenStream>) {
    let gr = &an.model.graph;
    let mut used = BTreeSet::new();
    for r in roots {
        used.extend(gr.variables(*r));
    }
    let mut binds = Vec::new();
    for (i, s) in decl.states.iter().enumerate() {
        if used.contains(&s.to_string()) {
            let i = n(i);
            binds.push(quote!(let #s: T = __mpc_x[#i];));
        }
    }
    for (j, u) in decl.inputs.iter().enumerate() {
        if used.contains(&u.to_string()) {
            let j = n(j);
            binds.push(quote!(let #u: T = __mpc_u[#j];));
        }
    }
    for p in &decl.params {
        if used.contains(&p.to_string()) {
            binds.push(quote!(let #p: T = T::lit(self.#p);));
        }
    }
    let idents: Vec<&syn::Ident> = decl
        .states
        .iter()
        .chain(&decl.inputs)
        .chain(&decl.params)
        .collect();
    let var = |name: &str| {
        let id = idents
            .iter()
            .find(|i| **i == name)
            .map(|i| (*i).clone())
            .unwrap_or_else(|| format_ident!("{}", name));
        quote!(#id)
    };
    let em = gr.emit_rust(
        roots,
        &EmitOptions {
            var: &var,
            temp_prefix: "__mpc_t",
        },
    );
    let lets = &em.lets;
    (quote!(#(#binds)* #(#lets)*), em.roots)
}

/// `impl NmpcModel<T> for Struct`: F and its Jacobians.
fn model_impl(decl: &ModelDecl, an: &Analysis, d: &NmpcData) -> TokenStream {
    let name = &decl.item.ident;
    let rt = quote!(__mpc::controller::nonlinear);
    let (rb, ro) = body(decl, an, &d.rhs);
    let mut all = d.rhs.clone();
    all.extend(&d.jx);
    all.extend(&d.ju);
    let (jb, jo) = body(decl, an, &all);
    let fi = (0..d.nx).map(n);
    let fi2 = (0..d.nx).map(n);
    let (fo, rest) = jo.split_at(d.nx);
    let (xo, uo) = rest.split_at(d.nx * d.nx);
    let xi = (0..d.nx * d.nx).map(n);
    let ui = (0..d.nx * d.nu).map(n);
    hygienic(quote! {
        /// F(x, u) = f(x) + g(x)u and its exact Jacobians ∂F/∂x, ∂F/∂u (row-major), for the
        /// nonlinear MPC's RK4 and its sensitivities.
        impl<T: __mpc::Real> #rt::NmpcModel<T> for #name {
            #[inline]
            #[allow(unused_variables)]
            fn rhs(&self, __mpc_x: &[T], __mpc_u: &[T], __mpc_f: &mut [T]) {
                #rb
                #(__mpc_f[#fi] = #ro;)*
            }
            #[inline]
            #[allow(unused_variables)]
            fn rhs_jac(&self, __mpc_x: &[T], __mpc_u: &[T], __mpc_f: &mut [T], __mpc_jx: &mut [T], __mpc_ju: &mut [T]) {
                #jb
                #(__mpc_f[#fi2] = #fo;)*
                #(__mpc_jx[#xi] = #xo;)*
                #(__mpc_ju[#ui] = #uo;)*
            }
        }
    })
}

fn consts(d: &NmpcData) -> TokenStream {
    let rt = q!(::mpc::__private::controller::nonlinear);
    let (nx, nu, nb) = (n(d.nx), n(d.nu), n(d.xb.len()));
    let nxx = n(d.nx * d.nx);
    let (q, r, p) = (flat(&d.q), flat(&d.r), flat(&d.p));
    let (x_ref, u_ref, u_min, u_max) = (
        flat(&d.x_ref),
        flat(&d.u_ref),
        flat(&d.u_min),
        flat(&d.u_max),
    );
    let xi = d.xb.iter().map(|b| n(b.0));
    let xs = flat(&d.xb.iter().map(|b| b.1).collect::<Vec<_>>());
    let xv = flat(&d.xb.iter().map(|b| b.2).collect::<Vec<_>>());
    let ts = Literal::f64_suffixed(d.ts);
    let (horizon, m) = (n(d.horizon), n(d.substeps));
    let (du_min, du_max) = (flat(&d.du_min), flat(&d.du_max));
    let nr = n(d
        .du_min
        .iter()
        .chain(&d.du_max)
        .filter(|v| v.abs() < NO_BOUND)
        .count());
    let soft = d.soft.is_some();
    let soft_w = flat(&{
        let (rho, w) = d.soft.unwrap_or((0.0, 0.0));
        [rho, w]
    });
    quote! {
        /// Nonlinear MPC: sample time T_s (s).
        pub const NMPC_SAMPLE_TIME: f64 = #ts;
        /// Nonlinear MPC: horizon N.
        pub const NMPC_HORIZON: usize = #horizon;
        /// Nonlinear MPC: RK4 substeps M per sample.
        pub const NMPC_SUBSTEPS: usize = #m;
        /// Nonlinear MPC: sizes.
        pub const NMPC_DIMS: #rt::NmpcDims = #rt::NmpcDims { nx: #nx, nu: #nu, horizon: #horizon, nb: #nb, nr: #nr, soft: #soft };
        /// Nonlinear MPC: diag Q.
        pub const NMPC_Q: [f64; #nx] = #q;
        /// Nonlinear MPC: diag R.
        pub const NMPC_R: [f64; #nu] = #r;
        /// Nonlinear MPC: the terminal weight P (n × n, row-major).
        pub const NMPC_P: [f64; #nxx] = #p;
        /// Nonlinear MPC: the declared state reference x_r.
        pub const NMPC_X_REF: [f64; #nx] = #x_ref;
        /// Nonlinear MPC: the declared input reference u_r.
        pub const NMPC_U_REF: [f64; #nu] = #u_ref;
        /// Nonlinear MPC: input limits (±1e30: none).
        pub const NMPC_U_MIN: [f64; #nu] = #u_min;
        /// Nonlinear MPC: input limits (±1e30: none).
        pub const NMPC_U_MAX: [f64; #nu] = #u_max;
        /// Nonlinear MPC: state-bound rows of a stage, the bounded state.
        pub const NMPC_XB_INDEX: [usize; #nb] = [#(#xi),*];
        /// Nonlinear MPC: state-bound rows, +1 upper, −1 lower.
        pub const NMPC_XB_SIGN: [f64; #nb] = #xs;
        /// Nonlinear MPC: state-bound rows, the signed bound.
        pub const NMPC_XB_BOUND: [f64; #nb] = #xv;
        /// Nonlinear MPC: input-rate limits on u_k − u_{k−1} (±1e30: none).
        pub const NMPC_DU_MIN: [f64; #nu] = #du_min;
        /// Nonlinear MPC: input-rate limits on u_k − u_{k−1} (±1e30: none).
        pub const NMPC_DU_MAX: [f64; #nu] = #du_max;
        /// Nonlinear MPC: soft state bounds, the slack penalty ρ and weight w (unused when hard).
        pub const NMPC_SOFT: [f64; 2] = #soft_w;
    }
}

/// The emitted items.
pub fn emit(decl: &ModelDecl, an: &Analysis, d: &NmpcData) -> TokenStream {
    let name = &decl.item.ident;
    let model = model_impl(decl, an, d);
    let consts = consts(d);
    let (ctrl, ctrl_impl) = controller(decl, d);
    let impls = crate::emit::private_impls(quote!(#model #ctrl_impl));
    quote! {
        #[allow(clippy::approx_constant)]
        impl #name {
            #consts
        }
        #ctrl
        #impls
    }
}

/// The controller struct (public, full paths) and its `impl` (for the private block).
fn controller(decl: &ModelDecl, d: &NmpcData) -> (TokenStream, TokenStream) {
    let name = &decl.item.ident;
    let ctrl = format_ident!("{}Nmpc", name);
    let (rt_pub, rt) = (
        q!(::mpc::__private::controller::nonlinear),
        q!(__mpc::controller::nonlinear),
    );
    let (nx, nu, nb, nxx) = (n(d.nx), n(d.nu), n(d.xb.len()), n(d.nx * d.nx));
    let lens = |rt: &TokenStream| {
        (
            q!(#rt::work_len(#name::NMPC_DIMS)),
            q!(#rt::iwork_len(#name::NMPC_DIMS)),
        )
    };
    let ((work_pub, iwork_pub), (work, iwork)) = (lens(&rt_pub), lens(&rt));
    let docs = description(d).into_iter().map(|s| {
        let s = format!(" {s}");
        quote!(#[doc = #s])
    });
    let sqp = d.sqp_iterations.map(|k| q!(settings.sqp_iterations = #k;));
    let tol = d.tolerance.map(|t| {
        let t = Literal::f64_suffixed(t);
        q!(settings.tolerance = T::lit(#t).max(T::lit(100.0) * T::epsilon());)
    });
    let qp_it = d.max_iterations.map(|k| q!(settings.qp.max_iter = #k;));
    let xs = q!(__mpc::nalgebra::SVector<T, #nx>);
    let methods = methods(decl, d);
    let strukt = q! {
        #(#docs)*
        pub struct #ctrl<T: ::mpc::__private::Real = f64> {
            model: #name,
            q: [T; #nx], r: [T; #nu], p: [T; #nxx], x_ref: [T; #nx], u_ref: [T; #nu],
            u_min: [T; #nu], u_max: [T; #nu], xb_sign: [T; #nb], xb_bound: [T; #nb],
            du_min: [T; #nu], du_max: [T; #nu], soft: [T; 2],
            work: [T; #work_pub], iwork: [usize; #iwork_pub],
            mem: #rt_pub::NmpcMem<T>,
            settings: #rt_pub::NmpcSettings<T>,
        }
    };
    let imp = q! {
        impl<T: __mpc::Real> #ctrl<T> {
            /// A controller for `model` (its fields are the parameters) with the declared data,
            /// cold-started at u_r.
            pub fn new(model: #name) -> Self {
                let c = |v: &[f64], out: &mut [T]| {
                    for (o, x) in out.iter_mut().zip(v) {
                        *o = T::lit(*x);
                    }
                };
                let z = T::zero();
                let mut settings = #rt::NmpcSettings::<T>::default();
                #sqp #tol #qp_it
                let mut s = Self {
                    model,
                    q: [z; #nx], r: [z; #nu], p: [z; #nxx], x_ref: [z; #nx], u_ref: [z; #nu],
                    u_min: [z; #nu], u_max: [z; #nu], xb_sign: [z; #nb], xb_bound: [z; #nb],
                    du_min: [z; #nu], du_max: [z; #nu], soft: [z; 2],
                    work: [z; #work], iwork: [0; #iwork],
                    mem: #rt::NmpcMem::default(),
                    settings,
                };
                c(&#name::NMPC_Q, &mut s.q);
                c(&#name::NMPC_R, &mut s.r);
                c(&#name::NMPC_P, &mut s.p);
                c(&#name::NMPC_X_REF, &mut s.x_ref);
                c(&#name::NMPC_U_REF, &mut s.u_ref);
                c(&#name::NMPC_U_MIN, &mut s.u_min);
                c(&#name::NMPC_U_MAX, &mut s.u_max);
                c(&#name::NMPC_XB_SIGN, &mut s.xb_sign);
                c(&#name::NMPC_XB_BOUND, &mut s.xb_bound);
                c(&#name::NMPC_DU_MIN, &mut s.du_min);
                c(&#name::NMPC_DU_MAX, &mut s.du_max);
                c(&#name::NMPC_SOFT, &mut s.soft);
                s.view().cold_start();
                s
            }

            /// The runtime's view of this controller (model, data, workspaces).
            pub fn view(&mut self) -> #rt::Nmpc<'_, T, #name> {
                #rt::Nmpc {
                    model: &self.model,
                    data: #rt::NmpcData {
                        dims: #name::NMPC_DIMS,
                        ts: T::lit(#name::NMPC_SAMPLE_TIME),
                        substeps: #name::NMPC_SUBSTEPS,
                        q: &self.q, r: &self.r, p: &self.p, x_ref: &self.x_ref, u_ref: &self.u_ref,
                        u_min: &self.u_min, u_max: &self.u_max,
                        xb_index: &#name::NMPC_XB_INDEX, xb_sign: &self.xb_sign, xb_bound: &self.xb_bound,
                        du_min: &self.du_min, du_max: &self.du_max, soft: self.soft,
                        settings: self.settings,
                    },
                    work: &mut self.work,
                    iwork: &mut self.iwork,
                    mem: &mut self.mem,
                }
            }

            /// The model (its parameters).
            pub fn model(&self) -> &#name {
                &self.model
            }

            /// The iteration settings (SQP limit, tolerances, the QP solver's).
            pub fn settings_mut(&mut self) -> &mut #rt::NmpcSettings<T> {
                &mut self.settings
            }

            /// Sets the references x_r, u_r (non-finite entries are refused); the next step
            /// re-linearises.
            pub fn set_reference(&mut self, x_ref: &#xs, u_ref: &__mpc::nalgebra::SVector<T, #nu>)
                -> ::core::result::Result<(), #rt::NmpcError>
            {
                if let ::core::option::Option::Some(i) = x_ref.iter().chain(u_ref.iter()).position(|v| !v.is_finite()) {
                    return ::core::result::Result::Err(#rt::NmpcError::NonFiniteReference(i));
                }
                self.x_ref.copy_from_slice(x_ref.as_slice());
                self.u_ref.copy_from_slice(u_ref.as_slice());
                self.mem.prepared = false;
                ::core::result::Result::Ok(())
            }

            #methods
        }
    };
    (strukt, imp)
}

fn methods(decl: &ModelDecl, d: &NmpcData) -> TokenStream {
    let name = &decl.item.ident;
    let rt = q!(__mpc::controller::nonlinear);
    let nu = n(d.nu);
    let nx = n(d.nx);
    let xs = q!(__mpc::nalgebra::SVector<T, #nx>);
    let res = q!(::core::result::Result<#rt::NmpcStep<T, #nu>, #rt::NmpcError>);
    q! {
        /// Preparation phase of a real-time iteration (before x(t) is known).
        pub fn prepare(&mut self) -> ::core::result::Result<(), #rt::NmpcError> {
            self.view().prepare()
        }

        /// Feedback phase: the QP for the measured x(t), u_0 to apply now.
        pub fn feedback(&mut self, x: &#xs) -> #res {
            let mut u = [T::zero(); #nu];
            let info = self.view().feedback(x.as_slice(), &mut u)?;
            ::core::result::Result::Ok(#rt::NmpcStep { u, info })
        }

        /// One real-time iteration: `prepare` then `feedback`.
        pub fn step(&mut self, x: &#xs) -> #res {
            self.prepare()?;
            self.feedback(x)
        }

        /// Converge-to-tolerance mode: SQP iterations at x(t) from the shifted previous solution
        /// (or the cold start) until the step is below the tolerance.
        pub fn solve(&mut self, x: &#xs) -> #res {
            let mut u = [T::zero(); #nu];
            let info = self.view().solve(x.as_slice(), &mut u, true)?;
            ::core::result::Result::Ok(#rt::NmpcStep { u, info })
        }

        /// Forgets the previous solution and the input applied last (the next step starts from
        /// u_r clamped, stage 0 without rate bounds).
        pub fn reset(&mut self) {
            self.view().reset();
        }

        /// Declares the input applied last, u_{−1} (clamped into the limits), to which the rate
        /// bounds of stage 0 refer; otherwise it is the input the controller returned last.
        pub fn set_previous_input(&mut self, u: &__mpc::nalgebra::SVector<T, #nu>)
            -> ::core::result::Result<(), #rt::NmpcError>
        {
            self.view().set_previous_input(u.as_slice())
        }

        /// The current input sequence U (N·m).
        pub fn u_seq(&self) -> &[T] {
            &self.work[..#rt::NmpcDims::nv(&#name::NMPC_DIMS)]
        }

        /// The NLP cost J of the current sequence from `x`.
        pub fn cost(&mut self, x: &#xs) -> T {
            self.view().cost(x.as_slice())
        }
    }
}
