//! Stage 1, parse: macro attribute tokens → declaration AST, keeping the user's tokens so that
//! every later error can point at them.

pub mod attr;
pub mod capi;
pub mod ctxt;
pub mod model;
pub mod mpc;
pub mod nonlinear_mpc;
pub mod normal_form_mpc;
pub mod symbol;
