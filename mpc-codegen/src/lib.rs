//! The `mpc` controller compiler as an ordinary library.
//!
//! The pipeline, one stage per module (see DESIGN.md): [`parse`] (tokens → declaration AST),
//! [`expr`] (the symbolic engine), analyse (symbolic and numeric analysis), synthesise (control laws, QP data), emit (tokens,
//! reports). The proc-macro crate `mpc-macros` is a thin shell over the `expand` entry points,
//! so everything here runs in plain unit tests.
#![warn(missing_docs)]

pub mod analyse;
pub mod emit;
pub mod expand;
pub mod expr;
pub mod inspect;
pub mod parse;
pub mod synth;
