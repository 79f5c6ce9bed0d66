//! Procedural macros of the `mpc` controller compiler: thin shells over `mpc_codegen::expand`
//! (every line of the compiler lives in the `mpc-codegen` library, where it is unit-tested).
//! Use them through the `mpc` crate, which re-exports them with the user-facing types of the
//! runtime; the generated code calls the runtime through the hidden `::mpc::__private`.
//!
//! - `#[control_affine(state = […], input = […], f = […], g = […], output = […], …)]` on a struct
//!   whose fields are the model's parameters: the Lie-derivative analysis and the
//!   feedback-linearising law, as an inherent `impl` on the struct.
//! - `#[linear_mpc(a = …, b = …, q = …, r = …, horizon = N, …)]`: the condensed QP data as
//!   constants and a controller type `<Struct>Mpc`. Stacked under `#[control_affine]` (without
//!   `a`, `b`), the model is linearised at its operating point.
//!
//! ```
//! #[mpc::control_affine(
//!     state = [x1, x2], input = [u],
//!     f = [x2, -(g / l) * x1.sin()],      // the pendulum (2.150)
//!     g = [0.0, 1.0 / (m * l.powi(2))],
//!     output = [x1],
//! )]
//! pub struct Pendulum { pub m: f64, pub l: f64, pub g: f64 }
//!
//! let p = Pendulum { m: 2.0, l: 0.5, g: 9.81 };
//! let x = mpc::SVector::<f64, 2>::new(0.3, 0.0);
//! // (2.152): u = m l² (v + (g/l) sin x1); with v = 0 it holds the pendulum where it is.
//! let u = p.linearizing_control(&x, &[0.0].into()).unwrap();
//! assert!((u[0] - 2.0 * 0.25 * (9.81 / 0.5) * 0.3f64.sin()).abs() < 1e-12);
//! assert_eq!(Pendulum::RELATIVE_DEGREE, [2]);
//! ```

use proc_macro::TokenStream;

#[doc = include_str!("../doc/control_affine.md")]
#[proc_macro_attribute]
pub fn control_affine(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::control_affine(attr.into(), item.into()).into()
}

#[doc = include_str!("../doc/linear_mpc.md")]
#[proc_macro_attribute]
pub fn linear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::linear_mpc(attr.into(), item.into()).into()
}

#[doc = include_str!("../doc/normal_form_mpc.md")]
#[proc_macro_attribute]
pub fn normal_form_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::normal_form_mpc(attr.into(), item.into()).into()
}

#[doc = include_str!("../doc/nonlinear_mpc.md")]
#[proc_macro_attribute]
pub fn nonlinear_mpc(attr: TokenStream, item: TokenStream) -> TokenStream {
    mpc_codegen::expand::nonlinear_mpc(attr.into(), item.into()).into()
}
