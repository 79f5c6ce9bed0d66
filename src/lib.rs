//! `mpc`: a controller compiler.
//!
//! Declare a system on a struct and the macros of this crate generate, inside `cargo build`,
//! specialised allocation-free Rust for it: the condensed MPC matrices and QP step of a
//! receding-horizon controller ([`linear_mpc`]), and the feedback-linearising control law found by
//! differentiating the output along the dynamics ([`control_affine`]).
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub use mpc_macros::*;
pub use mpc_runtime::*;

/// Items the emitted code refers to. Not a stable API: use the re-exports at the crate root.
#[doc(hidden)]
pub mod __private {
    pub use mpc_runtime::*;
    pub use nalgebra;
    pub use num_traits;
}
