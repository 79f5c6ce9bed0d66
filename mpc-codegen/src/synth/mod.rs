//! Stage 3, synthesise: control laws (the feedback-linearising law and its outer loop) and QP
//! data (condensed MPC).

pub mod check;
pub mod discretize;
pub mod feedback;
pub mod kalman;
pub mod modes;
pub mod mpc;
pub mod names;
pub mod nonlinear_mpc;
pub mod normal_form_mpc;
pub mod preview;
pub mod prune;
