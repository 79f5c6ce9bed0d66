//! Run-time data of a `#[linear_mpc]` controller beyond its step (issue 15.2–15.3): the
//! predicted state trajectory X = Āx(0) + B̄U (2.131) of the plan, and with `preview = true`
//! the step with a reference per stage (synth/preview.rs). Emitted as one more `impl` block of
//! the controller, beside the one of emit/mpc.rs.

use crate::synth::mpc::MpcSynth;
use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

fn usz(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

/// What the block needs from the controller's emission.
pub struct Parts<'a> {
    /// The declaration's struct (holds the tables).
    pub name: &'a Ident,
    /// The controller struct.
    pub ctrl: &'a Ident,
    /// Its step type (`PlantStep`).
    pub step_ty: &'a Ident,
    /// The synthesised data.
    pub s: &'a MpcSynth,
    /// Linearised at an operating point (`X_OP`, `U_OP` exist; the controller works in
    /// deviations).
    pub op: bool,
    /// The `where` bounds of the controller's main `impl` (the general step lives there).
    pub bounds: TokenStream,
}

/// The public consts (the preview table) and the `impl` blocks (for the private block,
/// `emit::private_impls`): `predicted_states` always, `step_with_preview` with a preview table.
pub fn emit(p: &Parts<'_>) -> (TokenStream, TokenStream) {
    let (name, ctrl, s) = (p.name, p.ctrl, p.s);
    let (n, m, nh) = (s.n, s.m, s.horizon);
    let (nx_l, nu_l, nh_l, nh1_l) = (usz(n), usz(m), usz(nh), usz(nh + 1));
    let bounds = &p.bounds;
    let (sub_op, add_op) = if p.op {
        (
            quote!(- T::lit(#name::X_OP[i])),
            quote!(+ T::lit(#name::X_OP[i])),
        )
    } else {
        (TokenStream::new(), TokenStream::new())
    };
    let d_hat = if s.offset_free {
        quote!(+ self.__mpc_ws.d_hat[j])
    } else {
        TokenStream::new()
    };
    let (preview_consts, preview) = preview(p);
    let impls = quote! {
        #preview
        impl<T: __mpc::Real> #ctrl<T>
        where
            #name: __mpc::controller::Tables<T>,
            #bounds
        {
            /// The predicted states x(0), …, x(N) of the last step's plan from `x0`, the state
            /// that step was given: X = Āx(0) + B̄U (2.131), by x(k+1) = A x(k) + B u(k) with U
            /// the sequence of [`Self::u_seq`] (the optimum, or the sequence applied when the
            /// solve did not finish). With offset-free tracking the model of the prediction has
            /// the disturbance estimate, x(k+1) = Ax + B(u + d̂). Absolute values for a
            /// linearised model. No heap: the array is returned by value.
            pub fn predicted_states(&self, x0: &[T; #nx_l]) -> [[T; #nx_l]; #nh1_l] {
                let mut xs = [[T::zero(); #nx_l]; #nh1_l];
                let mut x = [T::zero(); #nx_l];
                for i in 0..#nx_l {
                    x[i] = x0[i] #sub_op;
                }
                xs[0] = *x0;
                for k in 0..#nh_l {
                    let mut next = [T::zero(); #nx_l];
                    for (i, xn) in next.iter_mut().enumerate() {
                        let mut acc = T::zero();
                        for (j, xj) in x.iter().enumerate() {
                            acc += T::lit(#name::A[i * #nx_l + j]) * *xj;
                        }
                        for j in 0..#nu_l {
                            acc += T::lit(#name::B[i * #nu_l + j]) * (self.__mpc_ws.u_seq[k * #nu_l + j] #d_hat);
                        }
                        *xn = acc;
                    }
                    x = next;
                    for i in 0..#nx_l {
                        xs[k + 1][i] = x[i] #add_op;
                    }
                }
                xs
            }
        }
    };
    (preview_consts, impls)
}

/// The table F_R and `step_with_preview`, when `preview = true`.
fn preview(p: &Parts<'_>) -> (TokenStream, TokenStream) {
    let (name, ctrl, s, step_ty) = (p.name, p.ctrl, p.s, p.step_ty);
    if s.f_r.is_empty() {
        return Default::default();
    }
    let (n, nh) = (s.n, s.horizon);
    let (nx_l, nh_l, nz_l, ncol_l) = (usz(n), usz(nh), usz(s.nz), usz(nh * n));
    let len = usz(s.f_r.len());
    let table = format_ident!("__MPC_F_R");
    let vals = s.f_r.iter().map(|v| Literal::f64_unsuffixed(*v));
    let bounds = &p.bounds;
    let sub_op = if p.op {
        quote!(- T::lit(#name::X_OP[i]))
    } else {
        TokenStream::new()
    };
    let consts = quote! {
        #[allow(clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        impl #name {
            /// F_R (nz × N·n): the QP's linear term of a reference preview,
            /// ΔF = F_R (R − 1⊗x_r), F_R = [−2 S_u,1ᵀQ, …, −2 S_u,NᵀQ_N].
            #[doc(hidden)]
            pub const #table: [f64; #len] = [#(#vals),*];
        }
    };
    let impls = quote! {
        impl<T: __mpc::Real> #ctrl<T>
        where
            #name: __mpc::controller::Tables<T>,
            #bounds
        {
            /// [`Self::step`] with a reference preview: `refs[k − 1]` is the state reference for
            /// the predicted x(k), k = 1..N (the cost Σ (x(k) − r_k)ᵀQ(x(k) − r_k) + …, P at
            /// k = N), so the plan anticipates a reference that moves over the horizon. The
            /// input reference stays the one set. Only the QP's linear term changes (no new
            /// factorisation); the step takes the general path. An entry not finite or beyond
            /// the controller's range is `MpcError::ReferenceOutOfRange` (its index k·NX + i)
            /// and changes nothing. Absolute values for a linearised model. No heap.
            pub fn step_with_preview(&mut self, x: &[T; #nx_l], refs: &[[T; #nx_l]; #nh_l]) -> ::core::result::Result<#step_ty<T>, __mpc::controller::MpcError> {
                let mut r = [T::zero(); #ncol_l];
                for (k, rk) in refs.iter().enumerate() {
                    for (i, v) in rk.iter().enumerate() {
                        r[k * #nx_l + i] = *v #sub_op;
                    }
                }
                let mut df = [T::zero(); #nz_l];
                let mut xd = *x;
                for i in 0..#nx_l {
                    xd[i] = x[i] #sub_op;
                }
                let preview = __mpc::controller::Preview {
                    refs: &r,
                    f_r: &#name::#table,
                    df: &mut df,
                };
                self.__mpc_step_qp(&xd, ::core::option::Option::None, ::core::option::Option::Some(preview))
            }
        }
    };
    (consts, impls)
}
