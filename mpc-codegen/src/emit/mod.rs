//! Stage 4, emit: Rust tokens and reports from the synthesised data.

pub mod mpc;
pub mod report;
