//! Macro entry points: attribute and item tokens in, expanded tokens out.

pub mod linear_mpc;

pub use linear_mpc::linear_mpc;
