//! The macro entry points, `TokenStream → TokenStream`: parse, analyse, synthesise, emit; after
//! an error, the error and a stub of the API.

mod control_affine;
pub mod linear_mpc;

pub use control_affine::{control_affine, expand_model};
pub use linear_mpc::linear_mpc;

/// The attribute macros the CLI knows.
pub const MACROS: &[crate::inspect::Macro] = &[];
