//! The macro entry points, `TokenStream → TokenStream`: parse, analyse, synthesise, emit; after
//! an error, the error and a stub of the API (emit/fallback.rs).

mod control_affine;

pub use control_affine::{control_affine, expand_model};
