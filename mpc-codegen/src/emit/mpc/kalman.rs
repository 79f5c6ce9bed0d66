//! The steady-state Kalman filter of `observer = kalman` ([`crate::synth::kalman`]): its
//! tables as `pub const`s on the user's struct, the `KalmanTables` impls that hand them to
//! [`mpc_runtime::controller::kalman`], the controller's filter fields, and the methods
//! `observe`, `predict`, `step_output`, `state_estimate`, `set_state_estimate`. Nothing is
//! emitted without the filter (the other emitters take the `Option`s below as empty).

use super::plan::Plan;
use super::{arr, usz};
use crate::synth::kalman::KalmanSynth;
use proc_macro2::TokenStream;
use quote::quote;

const GAIN_DOC: &str = "```text
model:   ξ(k+1) = A_e ξ(k) + B_e u(k) + w(k),  y(k) = C_e ξ(k) + v(k),  w ~ (0, W_e), v ~ (0, V)
         ξ = x (A_e = A, B_e = B, C_e = C, W_e = W), or with offset_free ξ = [x; d]:
         A_e = [[A, B], [0, I]], B_e = [B; 0], C_e = [C, 0], W_e = diag(W, W_d)
DARE:    P = A_e P A_eᵀ − A_e P C_eᵀ (C_e P C_eᵀ + V)⁻¹ C_e P A_eᵀ + W_e      (P = KALMAN_P)
gain:    M = P C_eᵀ (C_e P C_eᵀ + V)⁻¹
correct: ξ̂(k|k)   = ξ̂(k|k−1) + M (y(k) − C_e ξ̂(k|k−1))                   (observe)
predict: ξ̂(k+1|k) = A_e ξ̂(k|k) + B_e u(k)                                  (predict)
```

The DARE is the LQR one of the dual pair (A_eᵀ, C_eᵀ) with weights (W_e, V), solved by `mpc_runtime::riccati::dare`.";

/// The filter of the plan's synthesis, if declared.
fn filter<'a>(p: &Plan<'a>) -> Option<&'a KalmanSynth> {
    p.s.kalman.as_ref()
}

/// `impl Plant { KALMAN_GAIN, … }` (public) and the `KalmanTables<f64>`/`<f32>` impls (for the
/// private block).
pub fn tables(p: &Plan<'_>) -> Option<(TokenStream, TokenStream)> {
    let k = filter(p)?;
    let name = p.name;
    let (ne, ny, m) = (k.ne, k.ny, p.s.m);
    let konst = |id: &str, doc: String, v: &[f64], hidden: bool| {
        let id = quote::format_ident!("{}", id);
        let (len, a) = (usz(v.len()), arr(v));
        let vis = if hidden {
            quote!(#[doc(hidden)])
        } else {
            quote!(#[doc = #doc])
        };
        quote!(#vis pub const #id: [f64; #len] = #a;)
    };
    let gain_doc = format!(
        "Steady-state Kalman gain M (current/filter form), {ne}×{ny} row-major, computed at compile time.\n\n{GAIN_DOC}"
    );
    let items = [
        konst("KALMAN_GAIN", gain_doc, &k.m, false),
        konst(
            "KALMAN_PREDICTOR_GAIN",
            format!(
                "Predictor-form Kalman gain L = A_e M ({ne}×{ny}): ξ̂(k+1|k) = A_e ξ̂(k|k−1) + B_e u + L (y − C_e ξ̂(k|k−1)); the error evolves by A_e − L C_e, spectral radius {:.6}.",
                k.rho
            ),
            &k.l,
            false,
        ),
        konst(
            "KALMAN_P",
            format!(
                "A priori steady-state estimation-error covariance P of the filter's DARE ({ne}×{ne}, see `KALMAN_GAIN`)."
            ),
            &k.p,
            false,
        ),
        konst("__MPC_KF_A", String::new(), &k.a_e, true),
        konst("__MPC_KF_B", String::new(), &k.b_e, true),
        konst("__MPC_KF_C", String::new(), &k.c_e, true),
    ];
    let doc_ne = if k.offset_free {
        "Number of states the Kalman filter estimates: NX + NU (the state and the input disturbance d)."
    } else {
        "Number of states the Kalman filter estimates (NX)."
    };
    let ne_l = usz(ne);
    let data = |ty: TokenStream, f32: bool| {
        let tab = |c: TokenStream| {
            if f32 {
                quote!(&__mpc::controller::cast_f32(&#name::#c))
            } else {
                quote!(&#name::#c)
            }
        };
        let (a, b, c, g) = (
            tab(quote!(__MPC_KF_A)),
            tab(quote!(__MPC_KF_B)),
            tab(quote!(__MPC_KF_C)),
            tab(quote!(KALMAN_GAIN)),
        );
        let (nu_l, ny_l) = (usz(m), usz(ny));
        quote! {
            impl __mpc::controller::kalman::KalmanTables<#ty> for #name {
                const KALMAN: __mpc::controller::kalman::KalmanData<'static, #ty> =
                    __mpc::controller::kalman::KalmanData {
                        ne: #ne_l,
                        nu: #nu_l,
                        ny: #ny_l,
                        a: #a,
                        b: #b,
                        c: #c,
                        m: #g,
                    };
            }
        }
    };
    let (d64, d32) = (data(quote!(f64), false), data(quote!(f32), true));
    let consts = quote! {
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            #[doc = #doc_ne]
            pub const KALMAN_NE: usize = #ne_l;
            #(#items)*
        }
    };
    Some((consts, quote!(#d64 #d32)))
}

/// The controller's filter fields: the a priori and corrected estimates, the innovation, and
/// whether the corrected one is of the current sample.
pub fn fields(p: &Plan<'_>) -> Option<TokenStream> {
    let k = filter(p)?;
    let (ne_l, ny_l) = (usz(k.ne), usz(k.ny));
    Some(quote! {
        __mpc_kf_prior: [T; #ne_l],
        __mpc_kf_post: [T; #ne_l],
        __mpc_kf_innov: [T; #ny_l],
        __mpc_kf_fresh: bool,
    })
}

/// The fields' initial values, written through the slot pointer `p` of `init_in_place`.
pub fn init_in_place(p: &Plan<'_>) -> Option<TokenStream> {
    filter(p)?;
    Some(quote! {
        __mpc::controller::place::fill(::core::ptr::addr_of_mut!((*p).__mpc_kf_prior), T::zero());
        __mpc::controller::place::fill(::core::ptr::addr_of_mut!((*p).__mpc_kf_post), T::zero());
        __mpc::controller::place::fill(::core::ptr::addr_of_mut!((*p).__mpc_kf_innov), T::zero());
        ::core::ptr::addr_of_mut!((*p).__mpc_kf_fresh).write(false);
    })
}

/// What `reset()` adds: the estimate back to the operating point (zero deviation), d̂ = 0.
pub fn reset(p: &Plan<'_>) -> Option<TokenStream> {
    filter(p)?;
    Some(quote! {
        self.__mpc_kf_prior.fill(T::zero());
        self.__mpc_kf_post.fill(T::zero());
        self.__mpc_kf_fresh = false;
    })
}

const OBSERVE_DOC: &str = "The Kalman filter's measurement update from the measured outputs `y` (y = Cx): \
     ξ̂(k|k) = ξ̂(k|k−1) + M (y − C ξ̂(k|k−1)) (M = `KALMAN_GAIN`); returns the state estimate x̂(k|k) \
     to give to `step`. With `offset_free`, the estimate d̂ of the input disturbance (`disturbance()`) \
     is updated too and is what the next `step` compensates. Call it once per sample, then `step`, \
     then `predict` with the input applied (or `step_output`, which does all three). A non-finite \
     `y` entry is `MpcError::NonFiniteOutput` and changes nothing (the estimate never turns NaN).";

const PREDICT_DOC: &str = "The Kalman filter's time update with the input `u` applied over this sample: \
     ξ̂(k+1|k) = A_e ξ̂(k|k) + B_e u (from the last `observe`; without one since the last \
     `predict`, a missed measurement, from the a priori estimate). A non-finite entry is \
     `MpcError::NonFiniteInput` and changes nothing.";

/// `impl PlantMpc<T> { observe, predict, step_output, state_estimate, set_state_estimate }`.
pub fn methods(p: &Plan<'_>, bounds: Option<TokenStream>) -> Option<TokenStream> {
    let k = filter(p)?;
    let (name, ctrl, step_ty) = (p.name, &p.ctrl, &p.step_ty);
    let (nx_l, nu_l, ny_l) = (&p.l.nx, &p.l.nu, &p.l.ny);
    let set_d = k
        .offset_free
        .then(|| quote!(self.__mpc_ws.d_hat.copy_from_slice(&self.__mpc_kf_post[#nx_l..]);));
    let (shift_y, shift_u, add_x, sub_x) = match p.op {
        Some(_) => {
            let y_op = arr(&p.y_op);
            (
                quote! {
                    let __mpc_y_op: [f64; #ny_l] = #y_op;
                    let mut __mpc_dy = *y;
                    for (v, o) in __mpc_dy.iter_mut().zip(__mpc_y_op.iter()) {
                        *v -= T::lit(*o);
                    }
                    let y = &__mpc_dy;
                },
                quote! {
                    let mut __mpc_du = *u;
                    for (v, o) in __mpc_du.iter_mut().zip(#name::U_OP.iter()) {
                        *v -= T::lit(*o);
                    }
                    let u = &__mpc_du;
                },
                quote!(+ T::lit(#name::X_OP[i])),
                quote!(- T::lit(#name::X_OP[i])),
            )
        }
        None => Default::default(),
    };
    let kf = quote!(&<#name as __mpc::controller::kalman::KalmanTables<T>>::KALMAN);
    Some(quote! {
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl<T: __mpc::Real> #ctrl<T>
        where
            #name: __mpc::controller::Tables<T>
                + __mpc::controller::kalman::KalmanTables<T>,
            #bounds
        {
            #[doc = #OBSERVE_DOC]
            pub fn observe(&mut self, y: &[T; #ny_l]) -> ::core::result::Result<[T; #nx_l], __mpc::controller::MpcError> {
                #shift_y
                __mpc::controller::kalman::correct(#kf, &self.__mpc_kf_prior, y, &mut self.__mpc_kf_post, &mut self.__mpc_kf_innov)?;
                self.__mpc_kf_fresh = true;
                #set_d
                ::core::result::Result::Ok(self.state_estimate())
            }

            #[doc = #PREDICT_DOC]
            pub fn predict(&mut self, u: &[T; #nu_l]) -> ::core::result::Result<(), __mpc::controller::MpcError> {
                #shift_u
                let __mpc_from = if self.__mpc_kf_fresh { self.__mpc_kf_post } else { self.__mpc_kf_prior };
                __mpc::controller::kalman::predict(#kf, &__mpc_from, u, &mut self.__mpc_kf_prior)?;
                self.__mpc_kf_fresh = false;
                ::core::result::Result::Ok(())
            }

            /// One sample of output feedback: `observe(y)`, `step` from the estimate x̂(k|k), and
            /// `predict` with the input it returns. When the plant gets another input than the
            /// step's (an outer saturation, a manual override), call the three yourself with
            /// the input applied. Errors of either call are returned; after one the filter is
            /// not advanced.
            pub fn step_output(&mut self, y: &[T; #ny_l]) -> ::core::result::Result<#step_ty<T>, __mpc::controller::MpcError> {
                let __mpc_x = self.observe(y)?;
                let __mpc_s = self.step(&__mpc_x)?;
                self.predict(&__mpc_s.u)?;
                ::core::result::Result::Ok(__mpc_s)
            }

            /// The filter's state estimate: x̂(k|k) after `observe`, else the prediction x̂(k|k−1).
            pub fn state_estimate(&self) -> [T; #nx_l] {
                let __mpc_e = if self.__mpc_kf_fresh { &self.__mpc_kf_post } else { &self.__mpc_kf_prior };
                let mut x = [T::zero(); #nx_l];
                for (i, v) in x.iter_mut().enumerate() {
                    *v = __mpc_e[i] #add_x;
                }
                x
            }

            /// Sets the filter's a priori state estimate x̂(k|k−1), e.g. a known initial state
            /// (the disturbance estimate is kept). A non-finite entry is an error and changes
            /// nothing.
            pub fn set_state_estimate(&mut self, x: &[T; #nx_l]) -> ::core::result::Result<(), __mpc::controller::MpcError> {
                __mpc::controller::check_state(x)?;
                for i in 0..#nx_l {
                    self.__mpc_kf_prior[i] = x[i] #sub_x;
                }
                self.__mpc_kf_fresh = false;
                ::core::result::Result::Ok(())
            }
        }
    })
}
