//! Stage 3, synthesise: control laws and QP data from the analysed declaration.

pub mod mpc;
