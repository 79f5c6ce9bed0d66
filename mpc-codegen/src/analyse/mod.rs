//! Stage 2, analyse: the symbolic analysis of a control-affine model (Lie derivatives, relative
//! degree, decoupling, normal form, zero dynamics, linearisability) and its exact linearisation.

pub mod lie;
pub mod linearize;
pub mod magnitude;
