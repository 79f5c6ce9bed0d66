//! The generated API of a `#[control_affine]` model: an inherent `impl` on the user's struct
//! with sizes as constants, the model (f, g, h, dynamics), the Lie derivatives (normal form z,
//! b(x), A(x)), the linearising law u = A(x)⁻¹(v − b(x)) and the outer loop. Every function is
//! generic over `T: Real` (`::mpc::__private::Real`) and uses nalgebra static types; every expression is
//! emitted once with common subexpressions bound by `let`. Doc comments show the derivation.

use crate::analyse::lie::Analysis;
use crate::expr::{EmitOptions, ExprId, Graph};
use crate::parse::model::ModelDecl;
use crate::synth::feedback::OuterGains;
use proc_macro2::{Group, Ident, Span, TokenStream, TokenTree};
use quote::{format_ident, quote};
use std::collections::BTreeSet;

/// Everything the emitter needs.
pub struct ModelEmit<'a> {
    /// The declaration.
    pub decl: &'a ModelDecl,
    /// The analysis.
    pub an: &'a Analysis,
    /// The outer loop, if declared.
    pub outer: Option<&'a OuterGains>,
}

/// An unsuffixed `usize` literal (`2`, not `2usize`), for readable output.
pub(super) fn n(v: usize) -> proc_macro2::Literal {
    proc_macro2::Literal::usize_unsuffixed(v)
}

/// An unsuffixed `f64` literal with round-trip digits (`6.0`, `1e-9`).
pub(super) fn fl(v: f64) -> TokenStream {
    let t = format!("{v:?}");
    let t = if t.contains('.') || t.contains('e') || t.contains("inf") || t.contains("NaN") {
        t
    } else {
        format!("{t}.0")
    };
    t.parse().unwrap_or_else(|_| quote!(0.0))
}

/// Re-spans every emitted local (`__mpc_x`, `__mpc_t0`, …) at `Span::mixed_site()`, so no user
/// name can reach one and no emitted binding can shadow a user's state or parameter (bound with
/// the user's own token). Names with the prefix are refused in the declaration
/// (`parse::model::reserved_name`), so every such identifier here is the macro's own.
pub fn hygienic(ts: TokenStream) -> TokenStream {
    ts.into_iter()
        .map(|tt| match tt {
            TokenTree::Ident(id) if id.to_string().starts_with("__mpc_") => {
                TokenTree::Ident(Ident::new(&id.to_string(), Span::mixed_site()))
            }
            TokenTree::Group(g) => {
                let mut out = Group::new(g.delimiter(), hygienic(g.stream()));
                out.set_span(g.span());
                TokenTree::Group(out)
            }
            other => other,
        })
        .collect()
}

/// The runtime in the emitted methods: the alias of `emit::private_impls`' block.
pub(super) fn rt() -> TokenStream {
    quote!(__mpc)
}

pub(super) fn svector(len: usize) -> TokenStream {
    let rt = rt();
    let len = n(len);
    quote!(#rt::nalgebra::SVector<T, #len>)
}

pub(super) fn smatrix(r: usize, c: usize) -> TokenStream {
    let rt = rt();
    let (r, c) = (n(r), n(c));
    quote!(#rt::nalgebra::SMatrix<T, #r, #c>)
}

/// `d`-th time derivative of output `i` (1-based) in plain text: y1, ẏ1, ÿ1, y1^(3), …
fn deriv(i: usize, d: usize) -> String {
    match d {
        0 => format!("y{i}"),
        1 => format!("y\u{307}{i}"),
        2 => format!("y\u{308}{i}"),
        _ => format!("y{i}^({d})"),
    }
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

pub(super) fn doc(lines: &[String]) -> TokenStream {
    let attrs = lines.iter().map(|l| {
        let l = format!(" {l}");
        quote!(#[doc = #l])
    });
    quote!(#(#attrs)*)
}

impl ModelEmit<'_> {
    fn gr(&self) -> &Graph {
        &self.an.model.graph
    }

    fn math(&self, e: ExprId) -> String {
        self.gr().to_math_within(e, 400)
    }

    /// The user's identifier for a state or parameter name (keeps the user's span).
    pub(super) fn ident_of(&self, name: &str) -> Ident {
        self.decl
            .states
            .iter()
            .chain(self.decl.params.iter())
            .find(|i| *i == name)
            .cloned()
            .unwrap_or_else(|| format_ident!("{}", name))
    }

    /// Bindings of the states and parameters the roots use, then the CSE `let`s, and the roots.
    fn body(&self, roots: &[ExprId]) -> (TokenStream, Vec<TokenStream>) {
        let gr = self.gr();
        let mut used = BTreeSet::new();
        for r in roots {
            used.extend(gr.variables(*r));
        }
        let mut binds = Vec::new();
        for (i, s) in self.decl.states.iter().enumerate() {
            if used.contains(&s.to_string()) {
                let i = n(i);
                binds.push(quote!(let #s: T = __mpc_x[#i];));
            }
        }
        for p in &self.decl.params {
            if used.contains(&p.to_string()) {
                binds.push(quote!(let #p: T = T::lit(self.#p);));
            }
        }
        let var = |name: &str| {
            let id = self.ident_of(name);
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

    pub(super) fn x_arg(&self) -> TokenStream {
        svector(self.decl.nx())
    }

    fn vector_fn(&self, name: &str, docs: &[String], roots: &[ExprId]) -> TokenStream {
        let (body, out) = self.body(roots);
        self.vector_fn_from(name, docs, body, &out)
    }

    /// `pub fn name(&self, x) -> SVector` returning `out` after `body`.
    fn vector_fn_from(
        &self,
        name: &str,
        docs: &[String],
        body: TokenStream,
        out: &[TokenStream],
    ) -> TokenStream {
        let name = format_ident!("{}", name);
        let (x, ret, d) = (self.x_arg(), svector(out.len()), doc(docs));
        quote! {
            #d
            #[inline]
            pub fn #name<T: __mpc::Real>(&self, x: &#x) -> #ret {
                let __mpc_x = x;
                #body
                <#ret>::from([#(#out),*])
            }
        }
    }

    /// A vector of Lie derivatives L_f^k h_i, `(i, k)` each: symbolic expressions, or read from
    /// the Taylor series (emit/jet.rs).
    fn lie_vector_fn(&self, name: &str, docs: &[String], which: &[(usize, usize)]) -> TokenStream {
        if self.an.jet.is_none() {
            let roots: Vec<ExprId> = which
                .iter()
                .map(|&(i, k)| self.an.chains[i].lie[k])
                .collect();
            return self.vector_fn(name, docs, &roots);
        }
        let (body, out) = self.series_values(which);
        let mut docs = docs.to_vec();
        docs.push(
            "Evaluated in Taylor mode (`derivatives = taylor`, or `auto` above \
             `mpc_codegen::analyse::lie::TAYLOR_ABOVE` operations): L_f^k h_i = k!·c_(i,k), the Taylor \
             coefficients of y_i along the flow of f (`mpc_runtime::taylor`)."
                .into(),
        );
        self.vector_fn_from(name, &docs, body, &out)
    }

    pub(crate) fn matrix_fn(
        &self,
        name: &str,
        docs: &[String],
        rows: &[Vec<ExprId>],
    ) -> TokenStream {
        let name = format_ident!("{}", name);
        let r = rows.len();
        let c = rows.first().map_or(0, |row| row.len());
        let flat: Vec<ExprId> = rows.iter().flatten().copied().collect();
        let (body, out) = self.body(&flat);
        let x = self.x_arg();
        let ret = smatrix(r, c);
        let d = doc(docs);
        quote! {
            #d
            #[inline]
            pub fn #name<T: __mpc::Real>(&self, x: &#x) -> #ret {
                let __mpc_x = x;
                #body
                <#ret>::from_row_slice(&[#(#out),*])
            }
        }
    }

    pub(super) fn param_checks(&self) -> TokenStream {
        let rt = rt();
        let checks = self.decl.params.iter().map(|p| {
            let name = p.to_string();
            quote! {
                if !self.#p.is_finite() {
                    return ::core::result::Result::Err(
                        #rt::feedback::FeedbackError::NonFiniteParameter { name: #name });
                }
            }
        });
        quote!(#(#checks)*)
    }

    fn state_check(&self) -> TokenStream {
        let rt = rt();
        quote! {
            if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_x.as_slice()) {
                return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteState { index });
            }
        }
    }

    /// Doc lines of the derivation of every output.
    fn derivation(&self) -> Vec<String> {
        let mut lines = Vec::new();
        let inputs: Vec<String> = self.decl.inputs.iter().map(|u| u.to_string()).collect();
        for (i, c) in self.an.chains.iter().enumerate() {
            let y = format!("y{}", i + 1);
            let yi = i + 1;
            lines.push(format!(
                "Output {y} = {}: relative degree {}.",
                self.math(c.lie[0]),
                c.r
            ));
            lines.push(String::new());
            // A `text` block: an indented block would be a doctest in the user's crate.
            lines.push("```text".into());
            for k in 1..c.r {
                lines.push(format!("{} = {}", deriv(yi, k), self.math(c.lie[k])));
            }
            let mut input_terms = Vec::new();
            for (j, a) in c.decoupling_row.iter().enumerate() {
                if self.gr().is_constant(*a) != Some(0.0) {
                    input_terms.push(format!("({})·{}", self.math(*a), inputs[j]));
                }
            }
            lines.push(format!(
                "{} = {} + {}",
                deriv(yi, c.r),
                self.math(c.lie[c.r]),
                input_terms.join(" + ")
            ));
            lines.push("```".into());
            lines.push(String::new());
        }
        lines
    }

    /// The generated items: the constants' `impl` (under the derivation's doc), the methods'
    /// `impl` in the private block, the integral controller, the self-check and the C API.
    pub fn emit(&self) -> TokenStream {
        let decl = self.decl;
        let an = self.an;
        let name = &decl.item.ident;
        let (nx, nu, ny, nz) = (decl.nx(), decl.nu(), decl.ny(), an.nz());
        let r = an.relative_degree();
        let tol = fl(decl.singular_tolerance);
        let zd = an.zero_dynamics;
        let (nxl, nul, nyl, nzl, zdl) = (n(nx), n(nu), n(ny), n(nz), n(zd));
        let rl = r.iter().map(|v| n(*v));
        let head = self.header();
        let (model_fns, mech_fns, lie_fns) = (self.model_fns(), self.mech_fns(), self.lie_fns());
        let (law_fn, outer_items) = (self.law_fn(), self.outer_items());
        let item = &decl.item;
        let (ig, tg, wc) = item.generics.split_for_impl();
        let self_check = if decl.self_check {
            self.self_check()
        } else {
            quote!()
        };
        let ((outer_consts, outer_fns), (integral_consts, integral_fns)) =
            (outer_items, self.integral_items());
        let (integral_struct, integral_impl) = self.integral_type();
        let items =
            hygienic(quote!(#model_fns #mech_fns #lie_fns #law_fn #outer_fns #integral_fns));
        let rmax = r.iter().copied().max().unwrap_or(0);
        let capi = super::capi::law(decl, rmax, self.outer.is_some());
        // The methods in the block that aliases the runtime (`emit::private_impls`).
        let impls = super::private_impls(quote! {
            // States and parameters are bound under the user's own names, in any case.
            #[allow(unused_parens, non_snake_case, clippy::possible_missing_comma)]
            impl #ig #name #tg #wc {
                #items
            }

            #integral_impl
        });
        quote! {
            #item

            #head
            impl #ig #name #tg #wc {
                /// Number of states n.
                pub const NX: usize = #nxl;
                /// Number of inputs m.
                pub const NU: usize = #nul;
                /// Number of outputs p.
                pub const NY: usize = #nyl;
                /// Number of normal-form coordinates Σ r_i.
                pub const NZ: usize = #nzl;
                /// Relative degree r_i of each output: the order of the first derivative of y_i in which an input appears.
                pub const RELATIVE_DEGREE: [usize; #nyl] = [#(#rl),*];
                /// Dimension of the zero dynamics, n − Σ r_i.
                pub const ZERO_DYNAMICS: usize = #zdl;
                /// `linearizing_control` refuses states where det A(x), relative to the magnitudes of the
                /// entries of each row of A(x), falls below this.
                pub const SINGULAR_TOLERANCE: f64 = #tol;
                #outer_consts
                #integral_consts
            }

            #integral_struct
            #impls
            #self_check
            #capi
        }
    }

    /// The doc comment of the `impl`: the derivation, normal form, law, zero dynamics.
    fn header(&self) -> TokenStream {
        let decl = self.decl;
        let an = self.an;
        let name = &decl.item.ident;
        let (nx, nu, nz) = (decl.nx(), decl.nu(), an.nz());
        let zd = an.zero_dynamics;
        let states: Vec<String> = decl.states.iter().map(|s| s.to_string()).collect();
        // Header doc: the derivation.
        let mut head = vec![format!(
            "Generated by `#[control_affine]` from the declaration of [`{name}`]: ẋ = f(x) + g(x)u, y = h(x), \
             x = ({}), u = ({}).",
            states.join(", "),
            decl.inputs
                .iter()
                .map(|u| u.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )];
        head.push(String::new());
        head.extend(self.derivation());
        let z_text: Vec<String> = an
            .chains
            .iter()
            .flat_map(|c| c.lie[..c.r].iter().map(|e| self.math(*e)))
            .collect();
        head.push(format!(
            "Normal form (2.171): `z = ({})`",
            z_text.join(", ")
        ));
        head.push(String::new());
        if decl.is_mechanical() {
            head.push(
                "Law (2.158): τ = M(q)·a_v + C(q, q̇)·q̇ + g(q), with a_v = v = q̈ the virtual input; M is never \
                 inverted."
                    .into(),
            );
        } else if nu == 1 {
            let c = &an.chains[0];
            head.push(format!(
                "Law (2.152), (2.173): u = (v − b(x)) / a(x) with `a(x) = {}` and `b(x) = {}`.",
                self.math(c.decoupling_row[0]),
                self.math(c.lie[c.r])
            ));
        } else {
            head.push(format!(
                "Law: u = A(x)⁻¹(v − b(x)), the {nu}×{nu} system solved at run time (LU with partial pivoting){}.",
                an.det
                    .map(|d| format!("; `det A(x) = {}`", self.math(d)))
                    .unwrap_or_default()
            ));
        }
        head.push(String::new());
        if zd == 0 {
            head.push(format!(
                "Σr = {} = n: no zero dynamics; the closed loop is exactly linear in z.",
                nz
            ));
        } else {
            let eig = an
                .zero_dynamics_eigenvalues
                .as_ref()
                .map(|e| {
                    format!(
                        " (linearised at the operating point, eigenvalues {})",
                        e.iter()
                            // A conjugate pair once, as re ± im·i.
                            .filter(|(_, im)| *im >= -1e-12)
                            .map(|(re, im)| if im.abs() < 1e-12 {
                                format!("{re:.6}")
                            } else {
                                format!("{re:.6} ± {:.6}i", im.abs())
                            })
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })
                .unwrap_or_else(|| " (not checked: `allow_non_minimum_phase = true`)".into());
            head.push(format!(
                "Σr = {nz} < n = {nx}: {zd} state{} of zero dynamics remain, unobservable from y{eig}.",
                if zd == 1 { "" } else { "s" }
            ));
        }
        if let Some(l) = &an.linearizability {
            head.push(String::new());
            head.push(format!(
                "Exact state linearisability at the operating point: rank [g, ad_f g, …, ad_f^{} g] = {} of {}, \
                 span{{g, …, ad_f^{} g}} {}involutive: {}.",
                nx - 1,
                l.rank,
                nx,
                nx.saturating_sub(2),
                if l.involutive { "" } else { "not " },
                if l.rank == nx && l.involutive {
                    "the state is exactly linearisable (an output of relative degree n exists)"
                } else {
                    "not exactly state-linearisable there"
                }
            ));
        }
        doc(&head)
    }

    /// f, g, h and the dynamics ẋ = f(x) + g(x)u.
    fn model_fns(&self) -> TokenStream {
        let model = &self.an.model;
        let (nx, nu) = (self.decl.nx(), self.decl.nu());
        // The model.
        let f_fn = self.vector_fn(
            "f",
            &["The drift f(x) of ẋ = f(x) + g(x)u.".into()],
            &model.f,
        );
        let g_rows: Vec<Vec<ExprId>> = (0..nx)
            .map(|i| (0..nu).map(|j| model.g[j][i]).collect())
            .collect();
        let g_fn = self.matrix_fn(
            "g",
            &["The input matrix g(x) of ẋ = f(x) + g(x)u (column j: input j).".into()],
            &g_rows,
        );
        let h_fn = self.vector_fn("h", &["The outputs y = h(x).".into()], &model.h);
        let xs = self.x_arg();
        let us = svector(nu);
        let dyn_fn = {
            let mut roots = model.f.clone();
            roots.extend(g_rows.iter().flatten().copied());
            let (body, out) = self.body(&roots);
            let (fo, go) = out.split_at(nx);
            let gr = self.gr();
            let terms = (0..nx).map(|i| {
                let f = &fo[i];
                let gs = (0..nu).filter_map(|j| {
                    let g = &go[i * nu + j];
                    let jj = n(j);
                    match gr.is_constant(g_rows[i][j]) {
                        Some(0.0) => None,
                        Some(1.0) => Some(quote!(+ __mpc_u[#jj])),
                        _ => Some(quote!(+ (#g) * __mpc_u[#jj])),
                    }
                });
                if gr.is_constant(model.f[i]) == Some(0.0) {
                    let mut gs: Vec<TokenStream> = gs.collect();
                    match gs.len() {
                        0 => quote!(#f),
                        _ => {
                            // Drop the leading `+`.
                            let first: TokenStream = gs.remove(0).into_iter().skip(1).collect();
                            quote!(#first #(#gs)*)
                        }
                    }
                } else {
                    quote!(#f #(#gs)*)
                }
            });
            quote! {
                /// ẋ = f(x) + g(x)u.
                #[inline]
                pub fn dynamics<T: __mpc::Real>(&self, x: &#xs, u: &#us) -> #xs {
                    let __mpc_x = x;
                    let __mpc_u = u;
                    #body
                    <#xs>::from([#(#terms),*])
                }
            }
        };

        quote!(#f_fn #g_fn #h_fn #dyn_fn)
    }

    /// The normal form z, b(x) and A(x).
    fn lie_fns(&self) -> TokenStream {
        let an = self.an;
        // Lie derivatives: (output, order) of z, then of b.
        let z_idx: Vec<(usize, usize)> = an
            .chains
            .iter()
            .enumerate()
            .flat_map(|(i, c)| (0..c.r).map(move |k| (i, k)))
            .collect();
        let b_idx: Vec<(usize, usize)> = an
            .chains
            .iter()
            .enumerate()
            .map(|(i, c)| (i, c.r))
            .collect();
        let nf_fn = self.lie_vector_fn(
            "normal_form",
            &[
                "Normal-form coordinates (2.171): z = (h_1, L_f h_1, …, L_f^(r_1−1) h_1, h_2, …), i.e. each output \
                 and its derivatives up to order r_i − 1."
                    .into(),
            ],
            &z_idx,
        );
        let b_fn = self.lie_vector_fn(
            "lie_f_r",
            &["b(x) = (L_f^(r_i) h_i): the part of y_i^(r_i) the inputs do not multiply.".into()],
            &b_idx,
        );
        let series = an.jet.as_ref().map(|j| self.series_fn(j));
        let a_rows: Vec<Vec<ExprId>> = an.chains.iter().map(|c| c.decoupling_row.clone()).collect();
        let a_fn = self.matrix_fn(
            "decoupling_matrix",
            &["The decoupling matrix A(x) = [L_gj L_f^(r_i−1) h_i], so that y^(r) = b(x) + A(x)u.".into()],
            &a_rows,
        );

        quote!(#series #nf_fn #b_fn #a_fn)
    }

    /// `linearizing_control`: (2.158) in mechanical form, u = A(x)⁻¹(v − b(x)) otherwise.
    fn law_fn(&self) -> TokenStream {
        let an = self.an;
        let model = &an.model;
        let rt = rt();
        let (nu, ny) = (self.decl.nu(), self.decl.ny());
        let (xs, us, ys) = (self.x_arg(), svector(nu), svector(ny));
        let a_rows: Vec<Vec<ExprId>> = an.chains.iter().map(|c| c.decoupling_row.clone()).collect();
        let b_roots: Vec<ExprId> = an.chains.iter().map(|c| c.lie[c.r]).collect();
        // The law.
        let pchecks = self.param_checks();
        let scheck = self.state_check();
        if let Some(mech) = &model.mechanical {
            // (2.158): τ = M(q) a_v + C(q, v) v + g(q)
            let nq = nu;
            let mut roots: Vec<ExprId> = mech.mass.iter().flatten().copied().collect();
            roots.extend(mech.coriolis.iter().flatten().copied());
            roots.extend(mech.gravity.iter().copied());
            let (body, out) = self.body(&roots);
            let vel: Vec<usize> = (nq..2 * nq).collect();
            let taus = (0..nq).map(|i| {
                let ms = (0..nq).map(|j| {
                    let m = &out[i * nq + j];
                    let j = n(j);
                    quote!(+ (#m) * __mpc_v[#j])
                });
                let cs = (0..nq).filter_map(|j| {
                    if self.gr().is_constant(mech.coriolis[i][j]) == Some(0.0) {
                        return None;
                    }
                    let c = &out[nq * nq + i * nq + j];
                    let k = n(vel[j]);
                    Some(quote!(+ (#c) * __mpc_x[#k]))
                });
                let g = &out[2 * nq * nq + i];
                quote!(#g #(#ms)* #(#cs)*)
            });
            quote! {
                /// The feedback-linearising law (2.158) τ = M(q)·a_v + C(q, q̇)·q̇ + g(q): with it q̈ = a_v = v
                /// (2.159). Errors (never NaN, never a panic) when the state, `v` or a parameter is not
                /// finite, or the result is not.
                pub fn linearizing_control<T: __mpc::Real>(&self, x: &#xs, v: &#ys)
                    -> ::core::result::Result<#us, #rt::feedback::FeedbackError> {
                    let __mpc_x = x;
                    let __mpc_v = v;
                    #scheck
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_v.as_slice()) {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteReference { index });
                    }
                    #pchecks
                    #body
                    let __mpc_tau: #us = <#us>::from([#(#taus),*]);
                    if #rt::feedback::first_non_finite(__mpc_tau.as_slice()).is_some() {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteResult);
                    }
                    ::core::result::Result::Ok(__mpc_tau)
                }
            }
        } else {
            let mut roots: Vec<ExprId> = a_rows.iter().flatten().copied().collect();
            if an.jet.is_none() {
                roots.extend(b_roots.iter().copied());
            }
            roots.extend(an.magnitude.iter().flatten().copied());
            let (mut body, mut out) = self.body(&roots);
            if an.jet.is_some() {
                let b_idx: Vec<(usize, usize)> = an
                    .chains
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (i, c.r))
                    .collect();
                let (sb, so) = self.series_values(&b_idx);
                body.extend(sb);
                let tail = out.split_off(nu * ny);
                out.extend(so);
                out.extend(tail);
            }
            let (ao, rest) = out.split_at(nu * ny);
            let (bo, so) = rest.split_at(ny);
            let w = bo.iter().enumerate().map(|(i, b)| {
                let i = n(i);
                quote!(__mpc_v[#i] - (#b))
            });
            let mm = n(nu * nu);
            let nu = n(nu);
            quote! {
                /// The feedback-linearising law u = A(x)⁻¹(v − b(x)) ((2.152), (2.173) are special cases): with
                /// it every output obeys y_i^(r_i) = v_i. Errors (never NaN, never a panic) where det A(x),
                /// relative to the magnitudes of the entries of each row of A(x), is below
                /// `SINGULAR_TOLERANCE` (the rule of `mpc_runtime::feedback::solve_decoupling`, also applied at the
                /// operating point at compile time), or the state, `v`, a parameter or the result is not finite.
                pub fn linearizing_control<T: __mpc::Real>(&self, x: &#xs, v: &#ys)
                    -> ::core::result::Result<#us, #rt::feedback::FeedbackError> {
                    let __mpc_x = x;
                    let __mpc_v = v;
                    #scheck
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_v.as_slice()) {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteReference { index });
                    }
                    #pchecks
                    #body
                    let mut __mpc_a: [T; #mm] = [#(#ao),*];
                    let __mpc_s: [T; #mm] = [#(#so),*];
                    let mut __mpc_w: [T; #nu] = [#(#w),*];
                    #rt::feedback::solve_decoupling(&mut __mpc_a, &__mpc_s, #nu, &mut __mpc_w, Self::SINGULAR_TOLERANCE)?;
                    ::core::result::Result::Ok(<#us>::from(__mpc_w))
                }
            }
        }
    }

    /// M(q), C(q, q̇), g(q) of the mechanical form.
    fn mech_fns(&self) -> TokenStream {
        let model = &self.an.model;
        if let Some(mech) = &model.mechanical {
            let m = self.matrix_fn(
                "mass_matrix",
                &["The inertia matrix M(q) of (2.154).".into()],
                &mech.mass,
            );
            let c = self.matrix_fn(
                "coriolis_matrix",
                &["The Coriolis matrix C(q, q̇) of (2.154).".into()],
                &mech.coriolis,
            );
            let g = self.vector_fn(
                "gravity_vector",
                &["The gravity vector g(q) of (2.154).".into()],
                &mech.gravity,
            );
            quote!(#m #c #g)
        } else {
            quote!()
        }
    }

    /// `GAINS` (a public const) and `outer_loop`, `control`, `constant_reference` (methods),
    /// when an outer loop is declared.
    fn outer_items(&self) -> (TokenStream, TokenStream) {
        let an = self.an;
        let rt = rt();
        let (nu, ny, nz) = (self.decl.nu(), self.decl.ny(), an.nz());
        let (xs, us, ys, zs) = (self.x_arg(), svector(nu), svector(ny), svector(nz));
        let rmax = an.relative_degree().iter().copied().max().unwrap_or(0);
        let nr = rmax + 1;
        let (nyl, rmaxl) = (n(ny), n(rmax));
        let pchecks = self.param_checks();
        // The outer loop.
        let nrs = smatrix(ny, nr);
        if let Some(o) = self.outer {
            let mut offset = 0usize;
            let comps = an.chains.iter().enumerate().map(|(i, c)| {
                let ri = c.r;
                let base = offset;
                let ii = n(i);
                let terms: Vec<TokenStream> = (0..ri)
                    .map(|k| {
                        let g = fl(o.gains[i][k]);
                        let zi = n(base + k);
                        let kk = n(k);
                        quote!(- T::lit(#g) * (__mpc_z[#zi] - __mpc_r[(#ii, #kk)]))
                    })
                    .collect();
                offset += ri;
                let ri = n(ri);
                quote!(__mpc_r[(#ii, #ri)] #(#terms)*)
            });
            let comps: Vec<TokenStream> = comps.collect();
            let gains_rows = o.gains.iter().map(|k| {
                let mut k = k.clone();
                k.resize(rmax, 0.0);
                let k = k.into_iter().map(fl);
                quote!([#(#k),*])
            });
            let pole_text: Vec<String> = o
                .poles
                .iter()
                .enumerate()
                .map(|(i, ps)| {
                    format!(
                        "y{}: {}",
                        i + 1,
                        ps.iter()
                            .map(|(re, im)| if im.abs() < 1e-9 {
                                format!("{}", round6(*re))
                            } else {
                                format!("{} ± {}i", round6(*re), round6(im.abs()))
                            })
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })
                .collect();
            let gains_doc = doc(&[
                "Outer-loop gains k_i0 … k_i(r_i−1) of each output (rows padded with zeros), computed at compile time \
                 as the coefficients of Π(s − p) over the desired poles."
                    .into(),
                format!("Closed-loop poles of the tracking error: {}.", pole_text.join("; ")),
            ]);
            let gains_doc = if o.integral.is_some() {
                let more = doc(&[
                    String::new(),
                    "With `integral = true` the poles are those of ξ = ∫e (r_i + 1 per output), the gain on ξ is \
                     `INTEGRAL_GAINS`, and `outer_loop`/`control` here apply these gains with ξ = 0; the loop with \
                     integral action is `control_integral` and the struct `…Integral`."
                        .into(),
                ]);
                quote!(#gains_doc #more)
            } else {
                gains_doc
            };
            let consts = quote! {
                #gains_doc
                pub const GAINS: [[f64; #rmaxl]; #nyl] = [#(#gains_rows),*];
            };
            let fns = quote! {
                /// The outer loop (2.145), (2.149), (2.160): v_i = y_ref,i^(r_i) − Σ_k k_ik (z_ik − y_ref,i^(k)),
                /// where row i of `y_ref` holds y_ref,i and its derivatives (entries past r_i are ignored).
                #[inline]
                pub fn outer_loop<T: __mpc::Real>(&self, z: &#zs, y_ref: &#nrs) -> #ys {
                    let __mpc_z = z;
                    let __mpc_r = y_ref;
                    <#ys>::from([#(#comps),*])
                }

                /// The whole controller: z = normal_form(x), v = outer_loop(z, y_ref), u = linearizing_control(x, v).
                pub fn control<T: __mpc::Real>(&self, x: &#xs, y_ref: &#nrs)
                    -> ::core::result::Result<#us, #rt::feedback::FeedbackError> {
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(y_ref.as_slice()) {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteReference { index });
                    }
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(x.as_slice()) {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteState { index });
                    }
                    #pchecks
                    // A finite state can still overflow z(x) or v: name that cause, not the reference.
                    let __mpc_z = self.normal_form(x);
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_z.as_slice()) {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteNormalForm { index });
                    }
                    let __mpc_v = self.outer_loop(&__mpc_z, y_ref);
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_v.as_slice()) {
                        return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteVirtualInput { index });
                    }
                    self.linearizing_control(x, &__mpc_v)
                }

                /// A constant reference: y_ref = y, all its derivatives zero.
                pub fn constant_reference<T: __mpc::Real>(y: &#ys) -> #nrs {
                    let mut __mpc_r = <#nrs>::zeros();
                    for __mpc_i in 0..#nyl {
                        __mpc_r[(__mpc_i, 0)] = y[__mpc_i];
                    }
                    __mpc_r
                }
            };
            (consts, fns)
        } else {
            Default::default()
        }
    }

    /// The optional `#[cfg(test)]` module: at pseudo-random states the generated items agree with
    /// each other: d/dt z_ik along f + g u equals z_i(k+1) (Lie derivatives against f and g, by
    /// central differences), and under the law y_i^(r_i) = v_i.
    fn self_check(&self) -> TokenStream {
        let decl = self.decl;
        let name = &decl.item.ident;
        // The name as written (`r#` dropped, case kept: `Plant` and `PLANT` are two modules).
        let modname = format_ident!("__mpc_self_check_{}", name);
        let (nx, nu, ny) = (decl.nx(), decl.nu(), decl.ny());
        let r = self.an.relative_degree();
        let x_op = &self.an.x_op;
        let params = decl.params.iter().map(|p| {
            let v = decl
                .nominal
                .iter()
                .find(|(k, _)| k == p)
                .map(|(_, v)| *v)
                .unwrap_or(1.0);
            quote!(#p: #v)
        });
        let ctor = if decl.params.is_empty() {
            match &decl.item.fields {
                syn::Fields::Named(_) => quote!(super::#name {}),
                _ => quote!(super::#name),
            }
        } else {
            quote!(super::#name { #(#params),* })
        };
        quote! {
            #[cfg(test)]
            #[allow(non_snake_case, unused_imports, dead_code, clippy::needless_range_loop)]
            mod #modname {
                use ::mpc::__private::nalgebra::SVector;

                struct Rng(u64);
                impl Rng {
                    fn next(&mut self) -> f64 {
                        self.0 ^= self.0 << 13;
                        self.0 ^= self.0 >> 7;
                        self.0 ^= self.0 << 17;
                        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
                    }
                }

                #[test]
                fn generated_law_gives_y_r_equal_v_and_lie_derivatives_match_f_g() {
                    let model = #ctor;
                    let r: [usize; #ny] = [#(#r),*];
                    let x_op: [f64; #nx] = [#(#x_op),*];
                    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
                    let mut checked = 0;
                    for _ in 0..200 {
                        let x = SVector::<f64, #nx>::from_fn(|i, _| x_op[i] + rng.next());
                        let u = SVector::<f64, #nu>::from_fn(|_, _| rng.next());
                        let v = SVector::<f64, #ny>::from_fn(|_, _| rng.next());
                        let Ok(u_law) = model.linearizing_control(&x, &v) else { continue };
                        // d/dt z along ẋ = f(x) + g(x)u, by central differences.
                        let ddt = |u: &SVector<f64, #nu>| {
                            let xd = model.dynamics(&x, u);
                            let eps = 1e-6 / (1.0 + xd.norm());
                            (model.normal_form(&(x + xd * eps)) - model.normal_form(&(x - xd * eps))) / (2.0 * eps)
                        };
                        let z = model.normal_form(&x);
                        let (dz, dz_law) = (ddt(&u), ddt(&u_law));
                        let ya = model.lie_f_r(&x) + model.decoupling_matrix(&x) * u;
                        let mut k0 = 0;
                        for i in 0..#ny {
                            for k in 0..r[i] {
                                let want = if k + 1 < r[i] { z[k0 + k + 1] } else { ya[i] };
                                let tol = 1e-5 * (1.0 + want.abs());
                                assert!((dz[k0 + k] - want).abs() <= tol,
                                    "d/dt z[{}] = {} but the Lie derivative gives {} at x = {:?}", k0 + k, dz[k0 + k], want, x);
                            }
                            let top = dz_law[k0 + r[i] - 1];
                            assert!((top - v[i]).abs() <= 1e-5 * (1.0 + v[i].abs()),
                                "under the law y{}^({}) = {} but v = {} at x = {:?}", i + 1, r[i], top, v[i], x);
                            k0 += r[i];
                        }
                        checked += 1;
                    }
                    assert!(checked >= 100, "only {} states away from the singular set", checked);
                }
            }
        }
    }
}
