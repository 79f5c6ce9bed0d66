//! Run-time faults of a generated feedback-linearising controller.
//!
//! The law u = A(x)⁻¹(v − b(x)) ((2.152), (2.158), (2.173) are special cases) can only be
//! evaluated where the decoupling matrix A(x) is invertible and the data are finite; everywhere
//! else the generated `linearizing_control` returns one of these values instead of NaN or a panic.

use crate::Real;

/// Why a generated feedback-linearising law could not produce an input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FeedbackError {
    /// |det A(x)| fell below the tolerance: the state is at (or too near) the singular set of the
    /// decoupling matrix, where the law would divide by (almost) zero. `det` is the value found.
    SingularDecoupling {
        /// det A(x) at the state given.
        det: f64,
        /// The tolerance it was compared with.
        tolerance: f64,
    },
    /// An entry of the state is NaN or infinite (checked before any computation).
    NonFiniteState {
        /// Index of the first offending entry.
        index: usize,
    },
    /// An entry of the virtual input or reference is NaN or infinite.
    NonFiniteReference {
        /// Index of the first offending entry.
        index: usize,
    },
    /// A parameter (struct field) is NaN or infinite.
    NonFiniteParameter {
        /// Name of the field.
        name: &'static str,
    },
    /// The state is finite but the model or the law evaluates to NaN or an infinity there
    /// (outside the domain of a function of the model, e.g. `ln` of a negative number).
    NonFiniteResult,
}

impl core::fmt::Display for FeedbackError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FeedbackError::SingularDecoupling { det, tolerance } => write!(
                f,
                "decoupling matrix is singular here: |det A(x)| = {:e} < {:e}",
                det.abs(),
                tolerance
            ),
            FeedbackError::NonFiniteState { index } => {
                write!(f, "state entry {index} is not finite")
            }
            FeedbackError::NonFiniteReference { index } => {
                write!(f, "virtual input or reference entry {index} is not finite")
            }
            FeedbackError::NonFiniteParameter { name } => {
                write!(f, "parameter `{name}` is not finite")
            }
            FeedbackError::NonFiniteResult => {
                f.write_str("the model or the law is not finite at this state")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for FeedbackError {}

/// Index of the first non-finite entry of `xs`, if any.
#[inline]
pub fn first_non_finite<T: Real>(xs: &[T]) -> Option<usize> {
    xs.iter().position(|v| !v.is_finite())
}

/// Solves the m×m system A u = w in place (row-major `a`, `w` overwritten by u) for a
/// feedback-linearising law. Refuses |det A| < `tolerance`, and, for m > 1, also an A that is
/// numerically rank-deficient relative to its size: |det A| / Π‖row_i‖ < `tolerance` (this
/// ratio is scale-free and at most 1 by Hadamard's inequality).
///
/// Returns the solution in `w` or a [`FeedbackError`] (then `w` holds no meaningful value);
/// never NaN, never a panic.
pub fn solve_decoupling<T: Real>(
    a: &mut [T],
    m: usize,
    w: &mut [T],
    tolerance: f64,
) -> Result<(), FeedbackError> {
    if a.len() < m * m || w.len() < m {
        return Err(FeedbackError::NonFiniteResult);
    }
    if a[..m * m]
        .iter()
        .chain(w[..m].iter())
        .any(|v| !v.is_finite())
    {
        return Err(FeedbackError::NonFiniteResult);
    }
    // Relative test: det A / Π‖row_i‖ is scale-free (Hadamard: its modulus is at most 1).
    let mut scale = T::one();
    for i in 0..m {
        let mut s = T::zero();
        for j in 0..m {
            s += a[i * m + j] * a[i * m + j];
        }
        let s = s.sqrt();
        if s == T::zero() {
            return Err(FeedbackError::SingularDecoupling {
                det: 0.0,
                tolerance,
            });
        }
        scale *= s;
    }
    let det = match crate::linalg::solve_in_place(a, m, w) {
        Ok(det) => det,
        Err(crate::linalg::LinalgError::Singular) => T::zero(),
        Err(_) => return Err(FeedbackError::NonFiniteResult),
    };
    let abs = det.abs().to_f64_lossless();
    let rel = (det / scale).abs().to_f64_lossless();
    if !(abs >= tolerance && (m == 1 || rel >= tolerance)) {
        return Err(FeedbackError::SingularDecoupling {
            det: det.to_f64_lossless(),
            tolerance,
        });
    }
    if w[..m].iter().any(|v| !v.is_finite()) {
        return Err(FeedbackError::NonFiniteResult);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_refuses_singular() {
        let mut a = [2.0_f64, 1.0, 1.0, 3.0];
        let mut w = [3.0, 5.0];
        solve_decoupling(&mut a, 2, &mut w, 1e-9).unwrap();
        assert!((w[0] - 0.8).abs() < 1e-12 && (w[1] - 1.4).abs() < 1e-12);
        let mut a = [1.0, 2.0, 2.0, 4.0];
        let mut w = [1.0, 1.0];
        assert!(matches!(
            solve_decoupling(&mut a, 2, &mut w, 1e-9),
            Err(FeedbackError::SingularDecoupling { .. })
        ));
        let mut a = [1.0e-12_f64];
        let mut w = [1.0];
        assert!(solve_decoupling(&mut a, 1, &mut w, 1e-9).is_err());
        let mut a = [1.0e-6_f64];
        let mut w = [1.0];
        assert!(solve_decoupling(&mut a, 1, &mut w, 1e-9).is_ok());
        assert!((w[0] - 1.0e6).abs() < 1e-3);
        // Large entries, tiny relative determinant: refused although |det| is large.
        let mut a = [1.0e6_f64, 1.0e6, 1.0e6, 1.0e6 + 1.0e-5];
        let mut w = [1.0, 1.0];
        assert!(solve_decoupling(&mut a, 2, &mut w, 1e-9).is_err());
        let mut a = [f64::NAN];
        assert_eq!(
            solve_decoupling(&mut a, 1, &mut w, 1e-9),
            Err(FeedbackError::NonFiniteResult)
        );
    }
}
