//! The `mpc` controller compiler as an ordinary library.
//!
//! The pipeline, one stage per module (see DESIGN.md): [`parse`] (tokens → declaration AST),
//! [`expr`] (the symbolic engine), [`analyse`] (Lie derivatives, relative degree, linearisation),
//! [`synth`] (control laws, QP data), [`emit`] (tokens, reports). The proc-macro crate
//! `mpc-macros` is a thin shell over the [`expand`] entry points, so everything here runs in
//! plain unit tests; [`inspect`] is the `mpc-codegen` CLI as a library.
//!
//! # The symbolic engine
//!
//! One arena of hash-consed expressions: parse, differentiate, take Lie derivatives, print as
//! plain math (SymPy-readable) or LaTeX, evaluate, emit Rust with common subexpressions shared.
//!
//! ```
//! use mpc_codegen::expr::Graph;
//!
//! let mut g = Graph::new();
//! let states = vec!["x1".to_string(), "x2".to_string()];
//! // The predator–prey drift (2.162) and output (2.165).
//! let f = [g.parse_str("x1.powi(2) + x2", &states)?, g.parse_str("x1", &states)?];
//! let h = g.var("x1");
//! let lf_h = g.lie_derivative(h, &f, &states); // ẏ = L_f h
//! assert_eq!(g.to_math(lf_h), "x1^2 + x2");
//! let lf2_h = g.lie_derivative(lf_h, &f, &states); // L_f² h
//! let env = |v: &str| match v { "x1" => Some(2.0), "x2" => Some(1.0), _ => None };
//! assert_eq!(g.eval(lf2_h, &env).unwrap(), 2.0 * 2.0 * 5.0 + 2.0); // 2x1(x1² + x2) + x1
//! # Ok::<(), syn::Error>(())
//! ```
//!
//! # What the compiler derives, as the CLI reports it
//!
//! [`inspect::report_source`] runs the same analysis as the macros on a source file and renders
//! it (Markdown, LaTeX, or the JSON contract of `mpc-codegen report`);
//! [`inspect::expand_source`] prints the emitted code.
//!
//! ```
//! use mpc_codegen::emit::report::Format;
//! use mpc_codegen::{expand::MACROS, inspect};
//!
//! let src = r#"
//!     #[mpc::control_affine(state = [x1, x2], input = [u], f = [x1.powi(2) + x2, x1],
//!                           g = [0.0, 1.0], output = [x1])]
//!     pub struct PredatorPrey;
//! "#;
//! let md = inspect::report_source(src, MACROS, Format::Markdown, None).unwrap();
//! assert!(md.contains("ÿ = 2*x1*(x1^2 + x2) + x1 + u"));
//! assert!(md.contains("u = -2*x1*(x1^2 + x2) - x1 + v"));
//! let code = inspect::expand_source(src, MACROS, None).unwrap();
//! assert!(code.contains("pub const RELATIVE_DEGREE: [usize; 1] = [2];"));
//! // Errors are the compiler's, with line and column.
//! let bad = "#[mpc::control_affine(state = [x1], input = [u], f = [y], g = [1.0], output = [x1])]
//! struct S;";
//! let errs = inspect::report_source(bad, MACROS, Format::Json, None).unwrap_err();
//! assert_eq!((errs[0].line, errs[0].column), (1, 55)); // on `y`
//! assert!(errs[0].message.contains("`y`"), "{}", errs[0].message);
//! ```
#![warn(missing_docs)]

pub mod analyse;
pub mod emit;
pub mod expand;
pub mod expr;
/// `mpc-codegen header`: the C header of the `c_api` entry points (feature `cli`).
#[cfg(feature = "cli")]
pub mod header;
#[cfg(feature = "cli")]
pub mod inspect;
pub mod parse;
pub mod synth;
