//! Stage 4, emit: quote tokens for the generated API (and reports), and the stub emitted after
//! an error.

pub mod fallback;
pub mod model;
pub mod mpc;
pub mod report;
