//! With `integral = true`: the outer loop with integral action (synth/feedback.rs). In the model's
//! `impl`, `INTEGRAL_GAINS`, `outer_loop_integral` and the stateless `control_integral`; after
//! it, the stateful `<Struct>Integral<T>` holding ξ_i = ∫(y_i − y_ref,i) dt (forward Euler), with
//! `control`, `control_conditional` and `control_clamped` (conditional integration against
//! windup). Declarations without the key emit none of it.

use super::model::{ModelEmit, doc, fl, hygienic, n, rt, smatrix, svector};
use proc_macro2::TokenStream;
use quote::{format_ident, quote};

impl ModelEmit<'_> {
    /// `(y_ref, nrs)`: the reference matrix type NY × (r_max + 1).
    fn reference_type(&self) -> TokenStream {
        let rmax = self.an.relative_degree().iter().copied().max().unwrap_or(0);
        smatrix(self.decl.ny(), rmax + 1)
    }

    /// The items of the model's `impl`, `INTEGRAL_GAINS` (for the constants' impl) and the
    /// methods (empty without integral action).
    pub(super) fn integral_items(&self) -> (TokenStream, TokenStream) {
        let Some(ki) = self.outer.and_then(|o| o.integral.as_ref()) else {
            return Default::default();
        };
        let rt = rt();
        let (nu, ny, nz) = (self.decl.nu(), self.decl.ny(), self.an.nz());
        let (xs, us, ys, zs) = (self.x_arg(), svector(nu), svector(ny), svector(nz));
        let nrs = self.reference_type();
        let nyl = n(ny);
        let kil = ki.iter().map(|k| fl(*k));
        let vs = ki.iter().enumerate().map(|(i, k)| {
            let (k, i) = (fl(*k), n(i));
            quote!(__mpc_v[#i] - T::lit(#k) * __mpc_xi[#i])
        });
        let mut offset = 0usize;
        let es: Vec<TokenStream> = self
            .an
            .chains
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let (zi, i) = (n(offset), n(i));
                offset += c.r;
                quote!(__mpc_z[#zi] - y_ref[(#i, 0)])
            })
            .collect();
        let pchecks = self.param_checks();
        let kdoc = doc(&[
            "Integral gains k_I,i of each output, on ξ_i = ∫(y_i − y_ref,i) dt (`integral = true`): with `GAINS`, \
             the ascending coefficients [k_I, k_0, …, k_(r−1)] of Π(s − p) over the r_i + 1 desired poles, so ξ_i \
             obeys ξ^(r+1) + k_(r−1) ξ^(r) + … + k_0 ξ̇ + k_I ξ = 0."
                .into(),
        ]);
        let consts = quote! {
            #kdoc
            pub const INTEGRAL_GAINS: [f64; #nyl] = [#(#kil),*];
        };
        let fns = quote! {
            /// The outer loop with integral action: v_i = y_ref,i^(r_i) − Σ_k k_ik (z_ik − y_ref,i^(k)) − k_I,i ξ_i,
            /// i.e. `outer_loop(z, y_ref)` minus `INTEGRAL_GAINS` times the integrated tracking error `xi`.
            #[inline]
            pub fn outer_loop_integral<T: __mpc::Real>(&self, z: &#zs, y_ref: &#nrs, xi: &#ys) -> #ys {
                let __mpc_v = self.outer_loop(z, y_ref);
                let __mpc_xi = xi;
                <#ys>::from([#(#vs),*])
            }

            /// The whole law with integral action for a given ξ (stateless; the struct `…Integral` keeps ξ):
            /// z = normal_form(x), v = outer_loop_integral(z, y_ref, xi), u = linearizing_control(x, v).
            /// Returns u and the tracking error e_i = y_i − y_ref,i, the integrand of ξ̇ = e.
            pub fn control_integral<T: __mpc::Real>(&self, x: &#xs, y_ref: &#nrs, xi: &#ys)
                -> ::core::result::Result<(#us, #ys), #rt::feedback::FeedbackError> {
                if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(y_ref.as_slice()) {
                    return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteReference { index });
                }
                if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(x.as_slice()) {
                    return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteState { index });
                }
                if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(xi.as_slice()) {
                    return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteIntegral { index });
                }
                #pchecks
                let __mpc_z = self.normal_form(x);
                if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_z.as_slice()) {
                    return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteNormalForm { index });
                }
                let __mpc_v = self.outer_loop_integral(&__mpc_z, y_ref, xi);
                if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(__mpc_v.as_slice()) {
                    return ::core::result::Result::Err(#rt::feedback::FeedbackError::NonFiniteVirtualInput { index });
                }
                let __mpc_u = self.linearizing_control(x, &__mpc_v)?;
                ::core::result::Result::Ok((__mpc_u, <#ys>::from([#(#es),*])))
            }
        };
        (consts, fns)
    }

    /// The doc comment of `<Struct>Integral`: the law, the integration, windup.
    fn integral_doc(&self) -> TokenStream {
        let name = &self.decl.item.ident;
        doc(&[
            format!(
                "The outer loop of [`{name}`] with integral action (`integral = true`): holds the integrated tracking \
                 errors ξ_i = ∫(y_i − y_ref,i) dt, one per output, and applies"
            ),
            String::new(),
            "```text".into(),
            "v_i = y_ref,i^(r_i) − Σ_k k_ik (y_i^(k) − y_ref,i^(k)) − k_I,i ξ_i".into(),
            "ξ_i ← ξ_i + dt · (y_i − y_ref,i)          (forward Euler, after u is computed)".into(),
            "```".into(),
            String::new(),
            format!(
                "with `{name}::GAINS` and `{name}::INTEGRAL_GAINS`. At rest ξ̇ = y − y_ref = 0, so a constant model \
                 error (a parameter off its declared value) leaves no steady-state offset."
            ),
            String::new(),
            "Windup: while the input is saturated the loop is open and ξ keeps growing. `control_clamped` \
             clamps u to given bounds and integrates only when no entry was clamped (conditional integration); \
             `control_conditional` lets the caller decide. On `Err` ξ is left unchanged. `reset` zeroes ξ."
                .into(),
        ])
    }

    /// `<Struct>Integral<T>`, the integrator state ξ (public), and the stateful law (its
    /// `impl`, for the private block; hygienic), both empty without integral action.
    pub(super) fn integral_type(&self) -> (TokenStream, TokenStream) {
        if self.outer.and_then(|o| o.integral.as_ref()).is_none() {
            return Default::default();
        }
        let rt = rt();
        let item = &self.decl.item;
        let (name, vis) = (&item.ident, &item.vis);
        let tname = format_ident!("{}Integral", name, span = name.span());
        let (ig, tg, wc) = item.generics.split_for_impl();
        let (nu, ny) = (self.decl.nu(), self.decl.ny());
        let (xs, us, ys) = (self.x_arg(), svector(nu), svector(ny));
        let nrs = self.reference_type();
        let fe = quote!(#rt::feedback::FeedbackError);
        let (nul, nyl) = (n(nu), n(ny));
        let head = self.integral_doc();
        let strukt = quote! {
            #head
            #[derive(Clone, Copy, Debug, PartialEq)]
            #vis struct #tname<T = f64> {
                xi: [T; #nyl],
            }
        };
        let methods = quote! {
            #[allow(unused_parens, non_snake_case, clippy::possible_missing_comma)]
            impl<T: __mpc::Real> #tname<T> {
                /// ξ = 0.
                pub fn new() -> Self {
                    Self { xi: [T::zero(); #nyl] }
                }

                /// Zeroes ξ (e.g. after a reference step or a manual override).
                pub fn reset(&mut self) {
                    self.xi = [T::zero(); #nyl];
                }

                /// The integrated tracking errors ξ.
                pub fn integral(&self) -> #ys {
                    <#ys>::from(self.xi)
                }

                /// Sets ξ (bumpless transfer from another controller); a non-finite entry is refused.
                pub fn set_integral(&mut self, xi: &#ys) -> ::core::result::Result<(), #fe> {
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(xi.as_slice()) {
                        return ::core::result::Result::Err(#fe::NonFiniteIntegral { index });
                    }
                    for __mpc_i in 0..#nyl {
                        self.xi[__mpc_i] = xi[__mpc_i];
                    }
                    ::core::result::Result::Ok(())
                }

                /// u for the state `x` and reference `y_ref` (rows: y_ref,i and its derivatives, as `control`),
                /// then ξ ← ξ + dt·(y − y_ref). Errors (never NaN, never a panic) as `control`, and for a `dt`
                /// that is not finite and positive or a ξ that would overflow; then ξ is unchanged.
                pub fn control #ig (&mut self, model: &#name #tg, x: &#xs, y_ref: &#nrs, dt: T)
                    -> ::core::result::Result<#us, #fe> #wc {
                    self.control_conditional(model, x, y_ref, dt, true)
                }

                /// As `control`, integrating only when `integrate` is true (conditional integration: pass
                /// `false` while the actuator saturates, so ξ does not wind up).
                pub fn control_conditional #ig (&mut self, model: &#name #tg, x: &#xs, y_ref: &#nrs, dt: T, integrate: bool)
                    -> ::core::result::Result<#us, #fe> #wc {
                    if !(dt.is_finite() && dt > T::zero()) {
                        return ::core::result::Result::Err(#fe::InvalidTimeStep { dt: dt.to_f64_lossless() });
                    }
                    let (__mpc_u, __mpc_e) = model.control_integral(x, y_ref, &<#ys>::from(self.xi))?;
                    if integrate {
                        self.integrate(&__mpc_e, dt)?;
                    }
                    ::core::result::Result::Ok(__mpc_u)
                }

                /// As `control`, with u clamped to [`u_min`, `u_max`] (infinite bounds allowed): ξ is integrated
                /// only when no entry of u was clamped (conditional integration against windup). Returns the
                /// clamped u; a NaN bound or u_min > u_max is an error.
                pub fn control_clamped #ig (&mut self, model: &#name #tg, x: &#xs, y_ref: &#nrs, dt: T,
                    u_min: &#us, u_max: &#us) -> ::core::result::Result<#us, #fe> #wc {
                    for __mpc_j in 0..#nul {
                        if !(u_min[__mpc_j] <= u_max[__mpc_j]) {
                            return ::core::result::Result::Err(#fe::InvalidInputBounds { index: __mpc_j });
                        }
                    }
                    if !(dt.is_finite() && dt > T::zero()) {
                        return ::core::result::Result::Err(#fe::InvalidTimeStep { dt: dt.to_f64_lossless() });
                    }
                    let (mut __mpc_u, __mpc_e) = model.control_integral(x, y_ref, &<#ys>::from(self.xi))?;
                    let mut __mpc_clamped = false;
                    for __mpc_j in 0..#nul {
                        if __mpc_u[__mpc_j] < u_min[__mpc_j] {
                            __mpc_u[__mpc_j] = u_min[__mpc_j];
                            __mpc_clamped = true;
                        } else if __mpc_u[__mpc_j] > u_max[__mpc_j] {
                            __mpc_u[__mpc_j] = u_max[__mpc_j];
                            __mpc_clamped = true;
                        }
                    }
                    if !__mpc_clamped {
                        self.integrate(&__mpc_e, dt)?;
                    }
                    ::core::result::Result::Ok(__mpc_u)
                }
            }

            impl<T: __mpc::Real> #tname<T> {
                /// ξ ← ξ + dt·e (forward Euler); ξ unchanged when the sum is not finite.
                fn integrate(&mut self, e: &#ys, dt: T) -> ::core::result::Result<(), #fe> {
                    let mut __mpc_next = self.xi;
                    for __mpc_i in 0..#nyl {
                        __mpc_next[__mpc_i] += e[__mpc_i] * dt;
                    }
                    if let ::core::option::Option::Some(index) = #rt::feedback::first_non_finite(&__mpc_next) {
                        return ::core::result::Result::Err(#fe::NonFiniteIntegral { index });
                    }
                    self.xi = __mpc_next;
                    ::core::result::Result::Ok(())
                }
            }

            impl<T: __mpc::Real> ::core::default::Default for #tname<T> {
                fn default() -> Self {
                    Self::new()
                }
            }
        };
        (strukt, hygienic(methods))
    }
}
