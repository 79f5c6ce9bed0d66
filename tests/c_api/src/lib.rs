//! The static library of tests/c_api.rs: `cargo build -p mpc-capi-check` gives
//! `libmpc_capi_check.a`, `mpc-codegen header src/decl.rs -o mpc_capi_check.h` its header.
#![no_std]

pub mod decl;
