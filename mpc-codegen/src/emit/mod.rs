//! Stage 4, emit: quote tokens for the generated API, the stub emitted after an error, and the
//! reports of what was derived.

pub mod capi;
pub mod fallback;
mod integral;
mod jet;
pub mod model;
pub mod mpc;
pub mod nonlinear_mpc;
pub mod normal_form_mpc;
#[cfg(feature = "cli")]
pub mod report;
pub mod runtime_data;
