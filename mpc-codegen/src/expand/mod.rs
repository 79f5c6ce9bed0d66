//! Macro entry points: attribute and item tokens in, expanded tokens out (the proc-macro crate
//! is a thin shell over these).

pub mod linear_mpc;

pub use linear_mpc::linear_mpc;

/// The attribute macros the CLI knows.
pub const MACROS: &[crate::inspect::Macro] = &[];
