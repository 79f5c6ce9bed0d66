//! The macro entry points, `TokenStream → TokenStream`: parse, analyse, synthesise, emit; after
//! an error, the error and a stub of the API (emit/fallback.rs).

mod control_affine;

pub use control_affine::{control_affine, expand_model};

/// The attribute macros the `mpc-codegen` CLI knows (wired in by the CLI integration).
pub const MACROS: &[crate::inspect::Macro] = &[];
