//! Numerics shared by the `mpc` controller compiler and the code it emits.
//!
//! Everything here is `no_std`, allocation-free and generic over the float type, so that one
//! implementation of each algorithm serves twice: the compiler (`mpc-codegen`) calls it at compile
//! time with `f64` to build the matrices it emits as constants, and the emitted controller calls
//! it at run time (for models whose parameters are only known then, and for the QP step).
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod condense;
pub mod controller;
pub mod linalg;
pub mod qp;
mod real;
pub mod riccati;
pub mod zoh;

pub use real::Real;
