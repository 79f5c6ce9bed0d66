//! Numerics shared by the `mpc` controller compiler and the code it emits.
//!
//! Everything here is `no_std`, allocation-free and generic over the float type, so that one
//! implementation of each algorithm serves twice: the compiler (`mpc-codegen`) calls it at compile
//! time with `f64` to build the matrices it emits as constants, and the emitted controller calls
//! it at run time (for models whose parameters are only known then, and for the QP step).
//!
//! Modules: [`linalg`] (dense kernels on row-major slices), [`zoh`] (zero-order hold),
//! [`riccati`] (discrete Riccati equation, LQR), [`condense`] (the prediction matrices and the
//! QP data (2.128)–(2.136)), [`qp`] (the QP (2.116)–(2.119): embedded dense dual active-set
//! solver; Clarabel behind feature `clarabel`), [`controller`] (the MPC step), [`feedback`]
//! (helpers of the feedback-linearising law), [`taylor`] (Taylor-mode Lie derivatives along the flow of f).
//!
//! # Example: a QP solve
//!
//! The seed's parabola P(z) = (z1 + 2)² + 10(z2 + 3)² (2.120), i.e. (2.116) with H = diag(2, 20)
//! and F = (4, 60) (2.123), under the inequality z1 + z2 ≤ −6 (2.118), which is active: the
//! optimum is z = (−32/11, −34/11). Workspaces are fixed-size arrays (their lengths are
//! `const fn`s), so this runs without a heap.
//!
//! ```
//! use mpc_runtime::qp::dense::{self, DenseQp, DenseSolver};
//! use mpc_runtime::qp::{QpDims, QpSettings, QpSolver, QpStatus, QpStep};
//!
//! const DIMS: QpDims = QpDims::new(2).with_ineq(1);
//! let h = [2.0f64, 0.0, 0.0, 20.0];
//! let f = [4.0, 60.0];
//! let w = [1.0, 1.0]; // W z ≤ v with W = [1 1], v = −6
//!
//! let mut linv = [0.0; dense::factor_len(2)];
//! dense::inverse_factor(&h, 2, &mut linv)?; // setup (at compile time for MPC)
//! let qp = DenseQp::new(DIMS, &linv, &[], &w)?;
//! let mut work = [0.0; dense::work_len(DIMS)];
//! let mut iwork = [0; dense::iwork_len(DIMS)];
//! let mut solver = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense())?;
//! let mut z = [0.0f64; 2];
//! let info = solver.solve(&QpStep::new(&f).ineq(&[-6.0]), &mut z)?;
//! assert_eq!(info.status, QpStatus::Solved);
//! assert_eq!(info.active, 1);
//! assert!((z[0] + 32.0 / 11.0).abs() < 1e-12 && (z[1] + 34.0 / 11.0).abs() < 1e-12);
//! # Ok::<(), mpc_runtime::qp::QpError>(())
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod capi;
pub mod condense;
pub mod controller;
pub mod feedback;
pub mod linalg;
pub mod qp;
mod real;
pub mod riccati;
pub mod taylor;
pub mod zoh;

pub use real::Real;
