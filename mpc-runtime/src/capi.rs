//! Status codes of the `extern "C"` entry points that `c_api = …` emits (one set for
//! controllers and laws). The generated header defines them per declaration as
//! `PREFIX_OK`, `PREFIX_INFEASIBLE`, …, with these values.
//!
//! Zero is success; a positive code means the call produced an input that is not the optimum
//! (the controller's fallback input, written to `u`); a negative code is a fault, and `u` was
//! not written.

use crate::controller::{MpcError, MpcStatus};
use crate::feedback::FeedbackError;
use core::ffi::c_int;

/// Success: the QP was solved / the law was evaluated; `u` holds the input.
pub const OK: c_int = 0;
/// The constraints cannot be met; `u` holds the fallback input.
pub const INFEASIBLE: c_int = 1;
/// The QP iteration limit was reached; `u` holds the fallback input.
pub const MAX_ITERATIONS: c_int = 2;
/// The QP solver broke down numerically; `u` holds the fallback input.
pub const NUMERICAL_ERROR: c_int = 3;
/// The QP solve did not finish (iteration limit or numerical breakdown), and `u` is from a
/// sequence checked to meet every constraint at this state (`MpcStatus::Feasible`): feasible,
/// not optimal.
pub const FEASIBLE: c_int = 4;
/// The caller's deadline stopped the solve; `u` holds the fallback input (not reached from C,
/// whose step has no deadline).
pub const TIME_LIMIT: c_int = 5;
/// A pointer argument is null.
pub const NULL_POINTER: c_int = -1;
/// A pointer argument is not aligned for its type (`double`, or the controller's alignment).
pub const MISALIGNED: c_int = -2;
/// The storage given to `PREFIX_init` is smaller than `PREFIX_size()`.
pub const TOO_SMALL: c_int = -3;
/// The state has a NaN or infinite entry.
pub const NON_FINITE_STATE: c_int = -4;
/// The state has an entry beyond the controller's range (`state_limit`).
pub const STATE_OUT_OF_RANGE: c_int = -5;
/// A reference (or the law's virtual input) has a NaN or infinite entry.
pub const NON_FINITE_REFERENCE: c_int = -6;
/// A parameter of the law is NaN or infinite.
pub const NON_FINITE_PARAMETER: c_int = -7;
/// The law's decoupling matrix is singular at this state (|det A(x)| below the tolerance).
pub const SINGULAR_DECOUPLING: c_int = -8;
/// The model or the law is not finite at this state.
pub const NON_FINITE_RESULT: c_int = -9;
/// An internal error of the controller (a bug in the generated code).
pub const INTERNAL: c_int = -10;
/// A bound given at run time is invalid or was not declared (`MpcError::InvalidBound`,
/// `MpcError::UndeclaredBound`); nothing changed.
pub const INVALID_BOUND: c_int = -11;

/// Every code with its name (without prefix) and meaning: what the header defines.
pub const CODES: &[(&str, c_int, &str)] = &[
    ("OK", OK, "success: u holds the input"),
    (
        "INFEASIBLE",
        INFEASIBLE,
        "the constraints cannot be met: u holds the fallback input",
    ),
    (
        "MAX_ITERATIONS",
        MAX_ITERATIONS,
        "the QP iteration limit was reached: u holds the fallback input",
    ),
    (
        "NUMERICAL_ERROR",
        NUMERICAL_ERROR,
        "the QP solver broke down: u holds the fallback input",
    ),
    (
        "FEASIBLE",
        FEASIBLE,
        "the solve did not finish: u is from a sequence checked feasible, not optimal",
    ),
    (
        "TIME_LIMIT",
        TIME_LIMIT,
        "the deadline stopped the solve: u holds the fallback input",
    ),
    (
        "NULL_POINTER",
        NULL_POINTER,
        "a pointer argument is null; nothing was written",
    ),
    (
        "MISALIGNED",
        MISALIGNED,
        "a pointer argument is misaligned; nothing was written",
    ),
    (
        "TOO_SMALL",
        TOO_SMALL,
        "the storage is smaller than PREFIX_size(); nothing was written",
    ),
    (
        "NON_FINITE_STATE",
        NON_FINITE_STATE,
        "the state has a NaN or infinite entry; nothing was written",
    ),
    (
        "STATE_OUT_OF_RANGE",
        STATE_OUT_OF_RANGE,
        "the state is beyond the controller's range; nothing was written",
    ),
    (
        "NON_FINITE_REFERENCE",
        NON_FINITE_REFERENCE,
        "a reference or virtual input is not finite; nothing was written",
    ),
    (
        "NON_FINITE_PARAMETER",
        NON_FINITE_PARAMETER,
        "a parameter is not finite; nothing was written",
    ),
    (
        "SINGULAR_DECOUPLING",
        SINGULAR_DECOUPLING,
        "the decoupling matrix is singular at this state; nothing was written",
    ),
    (
        "NON_FINITE_RESULT",
        NON_FINITE_RESULT,
        "the law is not finite at this state; nothing was written",
    ),
    (
        "INTERNAL",
        INTERNAL,
        "internal error of the generated code; nothing was written",
    ),
    (
        "INVALID_BOUND",
        INVALID_BOUND,
        "a bound is NaN, on the wrong side, below its lower one, or not declared; nothing changed",
    ),
];

/// The code of a step's outcome.
pub const fn status_code(s: MpcStatus) -> c_int {
    match s {
        MpcStatus::Solved => OK,
        MpcStatus::Infeasible => INFEASIBLE,
        MpcStatus::MaxIterations => MAX_ITERATIONS,
        MpcStatus::NumericalError => NUMERICAL_ERROR,
        MpcStatus::Feasible(..) => FEASIBLE,
        MpcStatus::TimeLimit => TIME_LIMIT,
    }
}

/// The code of a step's fault.
pub const fn error_code(e: &MpcError) -> c_int {
    match e {
        MpcError::NonFiniteState(_)
        | MpcError::NonFiniteOutput(_)
        | MpcError::NonFiniteInput(_) => NON_FINITE_STATE,
        MpcError::StateOutOfRange(_) => STATE_OUT_OF_RANGE,
        MpcError::NonFiniteReference(_) | MpcError::ReferenceOutOfRange(_) => NON_FINITE_REFERENCE,
        MpcError::Qp(_) | MpcError::Setup(_) => INTERNAL,
        MpcError::InvalidBound(_) | MpcError::UndeclaredBound(_) => INVALID_BOUND,
    }
}

/// The code of a law's fault.
pub const fn feedback_code(e: &FeedbackError) -> c_int {
    match e {
        FeedbackError::SingularDecoupling { .. } => SINGULAR_DECOUPLING,
        FeedbackError::NonFiniteState { .. } => NON_FINITE_STATE,
        FeedbackError::NonFiniteReference { .. } => NON_FINITE_REFERENCE,
        FeedbackError::NonFiniteParameter { .. } => NON_FINITE_PARAMETER,
        // z = Φ(x) or v overflowed on the way to u: a non-finite intermediate result.
        FeedbackError::NonFiniteResult
        | FeedbackError::NonFiniteNormalForm { .. }
        | FeedbackError::NonFiniteVirtualInput { .. } => NON_FINITE_RESULT,
        // Only the Rust API of `integral = true` returns these.
        FeedbackError::InvalidTimeStep { .. } | FeedbackError::InvalidInputBounds { .. } => {
            NON_FINITE_REFERENCE
        }
        FeedbackError::NonFiniteIntegral { .. } => NON_FINITE_RESULT,
    }
}

/// Whether `p` is non-null and aligned for `T`, and what code to return otherwise.
pub fn check_ptr<T>(p: *const T) -> Result<(), c_int> {
    if p.is_null() {
        Err(NULL_POINTER)
    } else if !p.is_aligned() {
        Err(MISALIGNED)
    } else {
        Ok(())
    }
}

/// Reads `N` doubles from `p` after [`check_ptr`].
///
/// # Safety
///
/// When `p` is non-null and aligned, it must be valid for reading `N` consecutive `f64`.
pub unsafe fn read<const N: usize>(p: *const f64) -> Result<[f64; N], c_int> {
    check_ptr(p)?;
    // SAFETY: non-null and aligned (checked); valid for N reads (the caller's contract).
    Ok(unsafe { p.cast::<[f64; N]>().read() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_and_listed() {
        for (i, a) in CODES.iter().enumerate() {
            for b in &CODES[i + 1..] {
                assert_ne!(a.1, b.1, "{} and {}", a.0, b.0);
                assert_ne!(a.0, b.0);
            }
        }
        assert_eq!(status_code(MpcStatus::Solved), OK);
        assert_eq!(
            error_code(&MpcError::StateOutOfRange(0)),
            STATE_OUT_OF_RANGE
        );
        assert_eq!(
            feedback_code(&FeedbackError::NonFiniteResult),
            NON_FINITE_RESULT
        );
    }

    #[test]
    fn null_and_misaligned_pointers_are_refused() {
        let v = [1.0f64, 2.0, 3.0];
        assert_eq!(check_ptr::<f64>(core::ptr::null()), Err(NULL_POINTER));
        let odd = (v.as_ptr() as *const u8).wrapping_add(1).cast::<f64>();
        assert_eq!(check_ptr(odd), Err(MISALIGNED));
        // SAFETY: v has three f64.
        assert_eq!(unsafe { read::<2>(v.as_ptr()) }, Ok([1.0, 2.0]));
    }
}
