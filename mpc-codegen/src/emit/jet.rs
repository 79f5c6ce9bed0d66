//! Taylor-mode evaluation of z = Φ(x) and b(x) (`derivatives = taylor`, or `auto` above
//! `analyse::lie::TAYLOR_ABOVE`): the private method `__mpc_lie_series` runs the program of
//! `expr::jet` (the flow of f and the outputs h, lowered once) for each Taylor order through
//! `mpc_runtime::taylor`, and `normal_form`, `lie_f_r` and the law read L_f^k h_i = k!·c_{i,k}
//! from it. Its code is one call per operation of f and h, whatever the relative degree.

use super::model::{ModelEmit, fl, n, rt};
use crate::expr::jet::{JetConst, JetOp, JetProgram};
use proc_macro2::TokenStream;
use quote::quote;

impl ModelEmit<'_> {
    /// Number of Taylor coefficients: max r_i + 1.
    fn jet_order(&self) -> usize {
        self.an.chains.iter().map(|c| c.r).max().unwrap_or(0) + 1
    }

    /// `fn __mpc_lie_series(&self, x) -> [[T; K]; p]`: the Taylor coefficients of each output
    /// along the flow.
    pub(super) fn series_fn(&self, jet: &JetProgram) -> TokenStream {
        let rt = rt();
        let k = n(self.jet_order());
        let slots = n(jet.slots);
        let p = n(jet.outputs.len());
        let x = self.x_arg();
        let states = (0..jet.states).map(|i| {
            let i = n(i);
            quote!(__mpc_s[#i][0] = __mpc_x[#i];)
        });
        let consts = jet.consts.iter().map(|(s, c)| {
            let s = n(*s);
            let v = match c {
                JetConst::Num(v) => {
                    let v = fl(*v);
                    quote!(T::lit(#v))
                }
                JetConst::Param(name) => {
                    let id = self.ident_of(name);
                    quote!(T::lit(self.#id))
                }
            };
            quote!(__mpc_s[#s][0] = #v;)
        });
        let init = jet.init.iter().map(|op| op_tokens(&rt, op, quote!(0)));
        let ops = jet.ops.iter().map(|op| op_tokens(&rt, op, quote!(__mpc_k)));
        let outs = jet.outputs.iter().map(|o| {
            let o = n(*o);
            quote!(__mpc_s[#o])
        });
        let doc = super::model::doc(&[format!(
            "Taylor coefficients c_(i,k), k = 0 … {}, of each output y_i(x(t)) along the flow ẋ = f(x) from x \
             (Taylor mode, `mpc_runtime::taylor`): L_f^k h_i(x) = k!·c_(i,k). A program of {} operations on {} \
             slots, run once per order; its size does not grow with the relative degree, where the symbolic \
             derivatives of nested functions grow by a constant factor per order.",
            self.jet_order() - 1,
            jet.len(),
            jet.slots
        )]);
        quote! {
            #doc
            #[inline]
            fn __mpc_lie_series<T: __mpc::Real>(&self, x: &#x) -> [[T; #k]; #p] {
                let __mpc_x = x;
                let mut __mpc_s = [[T::lit(0.0); #k]; #slots];
                #(#states)*
                #(#consts)*
                #(#init)*
                for __mpc_k in 0..#k {
                    #(#ops)*
                }
                [#(#outs),*]
            }
        }
    }

    /// `let __mpc_j = self.__mpc_lie_series(__mpc_x);` and the tokens of L_f^k h_i for each
    /// `(i, k)` of `which`.
    pub(super) fn series_values(
        &self,
        which: &[(usize, usize)],
    ) -> (TokenStream, Vec<TokenStream>) {
        let outs = which
            .iter()
            .map(|&(i, k)| {
                let fact: f64 = (1..=k).map(|j| j as f64).product();
                let (i, k) = (n(i), n(k));
                if fact == 1.0 {
                    quote!(__mpc_j[#i][#k])
                } else {
                    let fact = fl(fact);
                    quote!(__mpc_j[#i][#k] * T::lit(#fact))
                }
            })
            .collect();
        (quote!(let __mpc_j = self.__mpc_lie_series(__mpc_x);), outs)
    }
}

/// The call computing coefficient `k` of one operation.
fn op_tokens(rt: &TokenStream, op: &JetOp, k: TokenStream) -> TokenStream {
    let t = quote!(#rt::taylor);
    let s = quote!(&mut __mpc_s);
    match *op {
        JetOp::Integrate { x, f } => {
            let (x, f) = (n(x), n(f));
            quote!(#t::integrate(#s, #x, #f, #k);)
        }
        JetOp::Lin { dst, c, ref terms } => {
            let (dst, c) = (n(dst), fl(c));
            let terms = terms.iter().map(|&(a, w)| {
                let (a, w) = (n(a), fl(w));
                quote!((#a, T::lit(#w)))
            });
            quote!(#t::lin(#s, #dst, T::lit(#c), &[#(#terms),*], #k);)
        }
        JetOp::Mul { dst, a, b } | JetOp::Div { dst, a, b } => {
            let f = if matches!(op, JetOp::Mul { .. }) {
                quote!(mul)
            } else {
                quote!(div)
            };
            let (dst, a, b) = (n(dst), n(a), n(b));
            quote!(#t::#f(#s, #dst, #a, #b, #k);)
        }
        JetOp::Exp { dst, a }
        | JetOp::Ln { dst, a }
        | JetOp::Sqrt { dst, a }
        | JetOp::Abs { dst, a } => {
            let f = match op {
                JetOp::Exp { .. } => quote!(exp),
                JetOp::Ln { .. } => quote!(ln),
                JetOp::Sqrt { .. } => quote!(sqrt),
                _ => quote!(abs),
            };
            let (dst, a) = (n(dst), n(a));
            quote!(#t::#f(#s, #dst, #a, #k);)
        }
        JetOp::SinCos { sin, cos, a } => {
            let (sin, cos, a) = (n(sin), n(cos), n(a));
            quote!(#t::sin_cos(#s, #sin, #cos, #a, #k);)
        }
        JetOp::TanhTan { dst, w, a, sign } => {
            let (dst, w, a, sign) = (n(dst), n(w), n(a), fl(sign));
            quote!(#t::tanh_tan(#s, #dst, #w, #a, T::lit(#sign), #k);)
        }
        JetOp::Powf { dst, a, p } => {
            let (dst, a, p) = (n(dst), n(a), fl(p));
            quote!(#t::powf(#s, #dst, #a, T::lit(#p), #k);)
        }
        JetOp::Atan2 { dst, y, x, q } => {
            let (dst, y, x, q) = (n(dst), n(y), n(x), n(q));
            quote!(#t::atan2(#s, #dst, #y, #x, #q, #k);)
        }
    }
}
