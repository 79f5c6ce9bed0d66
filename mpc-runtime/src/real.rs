//! The float trait every emitted item is generic over.

use core::fmt::Debug;
use core::ops::{AddAssign, DivAssign, MulAssign, SubAssign};

/// A real scalar the emitted code computes with: `f64`, or `f32` for microcontrollers.
///
/// It is [`num_traits::Float`] (with `libm` underneath in `no_std` builds) plus the conversion of
/// the compile-time constants the emitter writes as `T::lit(0.5)`.
pub trait Real:
    num_traits::Float
    + Debug
    + Default
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Send
    + Sync
    + 'static
{
    /// Converts a constant computed in `f64` at compile time (rounds for `f32`).
    fn lit(v: f64) -> Self;
    /// Widens to `f64` (for reports, tolerances and diagnostics).
    fn to_f64_lossless(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn lit(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64_lossless(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn lit(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64_lossless(self) -> f64 {
        self as f64
    }
}
