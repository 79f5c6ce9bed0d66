//! `mpc`: a controller compiler.
//!
//! Declare a system on a struct and the macros of this crate generate, inside `cargo build`,
//! specialised allocation-free Rust for it: the condensed MPC matrices and QP step of a
//! receding-horizon controller ([`linear_mpc`]), and the feedback-linearising control law found by
//! differentiating the output along the dynamics ([`control_affine`]). The generated items are
//! generic over the float type, use only fixed-size arrays and build in `#![no_std]`; their doc
//! comments show the derivation (`cargo doc` on your crate, or `mpc-codegen report FILE.rs`).
//!
//! # Feedback linearisation
//!
//! The predator–prey model (2.162) with the output y = x1 (2.165): the compiler finds
//! ẏ = x1² + x2, ÿ = 2x1(x1² + x2) + x1 + u, relative degree 2, the normal form z = (y, ẏ)
//! (2.171) and the law u = −2x1(x1² + x2) − x1 + v; `poles` places the outer loop (2.145).
//!
//! ```
//! use mpc::__private::nalgebra::SVector;
//!
//! #[mpc::control_affine(
//!     state = [x1, x2], input = [u],
//!     f = [x1.powi(2) + x2, x1],
//!     g = [0.0, 1.0],
//!     output = [x1],
//!     poles = [-1.0, -2.0],
//! )]
//! pub struct PredatorPrey;
//!
//! assert_eq!(PredatorPrey::RELATIVE_DEGREE, [2]);
//! assert_eq!(PredatorPrey::ZERO_DYNAMICS, 0);
//! assert_eq!(PredatorPrey::GAINS, [[2.0, 3.0]]); // s² + 3s + 2 = (s + 1)(s + 2)
//!
//! // Closed loop: y = x1 is driven to 0.5 with the designed error dynamics ë + 3ė + 2e = 0.
//! let model = PredatorPrey;
//! let y_ref = PredatorPrey::constant_reference(&SVector::<f64, 1>::new(0.5));
//! let mut x = SVector::<f64, 2>::new(0.4, -0.3);
//! let dt = 1e-3;
//! for _ in 0..10_000 {
//!     let u = model.control(&x, &y_ref).expect("A(x) = 1 is never singular");
//!     x += model.dynamics(&x, &u) * dt; // explicit Euler, 10 s
//! }
//! assert!((x[0] - 0.5).abs() < 1e-3, "y = {}", x[0]);
//! // A non-finite state is refused, never propagated.
//! assert!(model.control(&SVector::<f64, 2>::new(f64::NAN, 0.0), &y_ref).is_err());
//! ```
//!
//! # Model-predictive control
//!
//! The double integrator x(k+1) = Ax(k) + Bu(k) (2.112) with |u| ≤ 1: H (2.135), F_x (2.136) and
//! the solver's factor are computed at compile time; `step` solves the QP (2.116) with the
//! embedded dual active-set solver, without allocating.
//!
//! ```
//! use mpc::controller::MpcStatus;
//!
//! #[mpc::linear_mpc(
//!     a = [[1.0, 0.1], [0.0, 1.0]],
//!     b = [[0.005], [0.1]],
//!     q = diag(1.0, 1.0),
//!     r = [[0.1]],
//!     horizon = 20,
//!     u_min = [-1.0],
//!     u_max = [1.0],
//! )]
//! pub struct DoubleIntegrator;
//!
//! assert_eq!(DoubleIntegrator::HORIZON, 20);
//! assert!(DoubleIntegrator::COND_H >= 1.0);
//! let mut ctrl = DoubleIntegratorMpc::new();
//! let mut x = [5.0, 0.0];
//! for _ in 0..150 {
//!     let s = ctrl.step(&x).expect("finite state");
//!     assert_eq!(s.status, MpcStatus::Solved);
//!     assert!((-1.0..=1.0).contains(&s.u[0]));
//!     x = [x[0] + 0.1 * x[1] + 0.005 * s.u[0], x[1] + 0.1 * s.u[0]];
//! }
//! assert!(x[0].abs() < 1e-2 && x[1].abs() < 1e-2, "{x:?}");
//! ```
//!
//! # Inspecting what was generated
//!
//! The `mpc-codegen` binary (crate `mpc-codegen`) prints the emitted code
//! (`mpc-codegen expand FILE.rs`) and the derivation (`mpc-codegen report FILE.rs --format
//! md|latex|json`). The crates: `mpc-macros` (the proc-macros, re-exported here), `mpc-codegen`
//! (the compiler as a library), `mpc-runtime` (the `no_std` numerics, re-exported here).
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

#[cfg(feature = "plot")]
pub mod plot;

pub use mpc_macros::*;
pub use mpc_runtime::*;
/// The linear-algebra crate of the generated API: `control_affine` methods take and return
/// its statically sized vectors and matrices.
pub use nalgebra;
/// Statically sized matrices (`SMatrix<f64, 2, 1>`), as in the generated API's signatures.
pub use nalgebra::SMatrix;
/// Statically sized column vectors (`SVector<f64, 2>`), as in the generated API's signatures.
pub use nalgebra::SVector;

/// Items the emitted code refers to. Not a stable API: use the re-exports at the crate root.
#[doc(hidden)]
pub mod __private {
    pub use mpc_runtime::*;
    pub use nalgebra;
    pub use num_traits;
}
