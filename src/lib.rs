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
//! use mpc::SVector;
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
//! (the compiler as a library), `mpc-runtime` (the `no_std` numerics the generated code calls;
//! its user-facing types are re-exported here).
//!
//! # The public API
//!
//! - The macros: [`control_affine`] (feedback linearisation), [`linear_mpc`] (condensed linear
//!   MPC), [`normal_form_mpc`] (MPC on the normal form), [`nonlinear_mpc`] (nonlinear MPC).
//! - [`Real`], the float types (`f64`, `f32`) the generated items are generic over, and
//!   [`nalgebra`] with [`SVector`] and [`SMatrix`], the vector and matrix types of the
//!   `control_affine` API.
//! - [`controller`]: what an MPC step returns and how it fails ([`controller::Step`],
//!   [`controller::MpcStatus`] with [`controller::Unfinished`] and [`controller::Candidate`],
//!   [`controller::MpcError`], [`controller::state_limit`]), building a large controller in
//!   place ([`controller::place`]), and the results of the normal-form and nonlinear
//!   controllers ([`controller::normal_form`], [`controller::nonlinear`]).
//! - [`feedback::FeedbackError`]: the faults of the feedback-linearising law.
//! - [`qp`]: the QP interface the controllers solve through — [`qp::QpSettings`] (a
//!   controller's `settings_mut()`), [`qp::QpStatus`], [`qp::QpError`] — and the solvers to call
//!   directly: the embedded dense solver [`qp::dense`] and, with feature `clarabel`, the
//!   Clarabel backend `qp::clarabel`.
//! - `plot` (feature `plot`): SVG plots of closed-loop runs.
//!
//! Everything else the generated code needs (its tables' types, the step kernels, the
//! condensing, ZOH and Riccati code) is reached through a hidden module and is not part of
//! the API.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

#[cfg(feature = "plot")]
pub mod plot;

pub use mpc_macros::*;
/// The float types the generated controllers are generic over (`f64`, `f32`).
pub use mpc_runtime::Real;
/// The linear-algebra crate of the generated API: `control_affine` methods take and return
/// its statically sized vectors and matrices.
pub use nalgebra;
/// Statically sized matrices (`SMatrix<f64, 2, 1>`), as in the generated API's signatures.
pub use nalgebra::SMatrix;
/// Statically sized column vectors (`SVector<f64, 2>`), as in the generated API's signatures.
pub use nalgebra::SVector;

pub mod controller {
    //! What the generated MPC controllers return and take: statuses, errors, the step's result,
    //! and building a large controller in place.
    //!
    //! A `#[linear_mpc]` controller's `step` returns `Result<Step<T, NU>, MpcError>` (the emitted
    //! `<Struct>Step<T>` is an alias of [`Step`]); [`MpcStatus`] says whether the QP was solved and,
    //! when it was not, why and which input was applied ([`Unfinished`], [`Candidate`]).
    //! [`Indexing`] is the type of the struct's `INDEXING` constant (how its prediction
    //! matrices are indexed).

    pub use mpc_runtime::condense::Indexing;
    pub use mpc_runtime::controller::{
        Candidate, MpcError, MpcStatus, Step, Unfinished, state_limit,
    };

    pub mod place {
        //! Building a generated controller where it will live — a `static`, a `Box`, or caller
        //! storage — without first building it on the stack.
        //!
        //! Every controller `#[linear_mpc]` emits implements [`InPlace`]: `init_in_place` writes its
        //! fields one by one into a `MaybeUninit` slot, and [`InPlace::new_boxed`] (feature `std`)
        //! does so into a fresh heap allocation. A controller larger than [`LARGE_BYTES`] draws a
        //! compile-time warning (its `new()` builds it on the stack).

        pub use mpc_runtime::controller::place::{InPlace, LARGE_BYTES};
    }

    pub mod normal_form {
        //! The results of a `#[normal_form_mpc]` controller (MPC on the feedback-linearised
        //! normal form).

        pub use mpc_runtime::controller::normal_form::{LaterStages, NfMpcError, NfStep};
    }

    pub mod nonlinear {
        //! The results and settings of a `#[nonlinear_mpc]` controller (real-time SQP iterations),
        //! and its runtime view ([`Nmpc`], returned by the controller's `view()`).

        pub use mpc_runtime::controller::nonlinear::{
            Nmpc, NmpcDims, NmpcError, NmpcInfo, NmpcModel, NmpcSettings, NmpcStatus, NmpcStep,
        };
    }
}

pub mod feedback {
    //! The errors of the feedback-linearising law of `#[control_affine]`.

    pub use mpc_runtime::feedback::FeedbackError;
}

pub mod qp {
    //! Quadratic programs in the form (2.116)–(2.119) and the solvers behind one interface
    //! ([`QpSolver`]): the embedded dense dual active-set solver ([`dense`], the one the MPC
    //! controllers run) and, with feature `clarabel`, the Clarabel interior-point backend
    //! (`clarabel::ClarabelQp`). A controller's `settings_mut()` gives its [`QpSettings`].

    #[cfg(feature = "clarabel")]
    pub use mpc_runtime::qp::clarabel;
    pub use mpc_runtime::qp::dense;
    pub use mpc_runtime::qp::{
        NO_BOUND, QpDims, QpError, QpInfo, QpSettings, QpSolver, QpStatus, QpStep,
    };
}

/// Items the emitted code refers to. Not a stable API: use the re-exports at the crate root.
#[doc(hidden)]
pub mod __private {
    pub use mpc_runtime::*;
    pub use nalgebra;
    pub use num_traits;
}
