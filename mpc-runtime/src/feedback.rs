//! Run-time faults of a generated feedback-linearising controller.
//!
//! The law u = A(x)⁻¹(v − b(x)) ((2.152), (2.158), (2.173) are special cases) can only be
//! evaluated where the decoupling matrix A(x) is invertible and the data are finite; everywhere
//! else the generated `linearizing_control` returns one of these values instead of NaN or a panic.

use crate::Real;

/// Why a generated feedback-linearising law could not produce an input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FeedbackError {
    /// |det A(x)|, relative to the magnitudes of the entries of A(x), fell below the tolerance:
    /// the state is at (or too near) the singular set of the decoupling matrix, where the law
    /// would divide by (almost) zero.
    SingularDecoupling {
        /// det A(x) at the state given.
        det: f64,
        /// det A(x) / Π‖S_i(x)‖: the determinant relative to the magnitudes of the entries of
        /// each row (see [`solve_decoupling`]), the number compared with the tolerance.
        ratio: f64,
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
    /// The state, reference and parameters are finite, but a normal-form coordinate z_index(x)
    /// (an output or one of its Lie derivatives) is not: it overflows, or leaves the domain of a
    /// function of the model, at this state.
    NonFiniteNormalForm {
        /// Index of the first offending coordinate of z.
        index: usize,
    },
    /// z(x) and the reference are finite, but the outer loop's virtual input v_index overflows
    /// (gains times tracking errors).
    NonFiniteVirtualInput {
        /// Index of the first offending entry of v.
        index: usize,
    },
    /// The time step of an outer loop with integral action (`integral = true`) is not a finite
    /// positive number.
    InvalidTimeStep {
        /// The step given.
        dt: f64,
    },
    /// The integrated tracking error ξ_index of an outer loop with integral action would overflow
    /// (or was set to a non-finite value); the integrator keeps its previous value.
    NonFiniteIntegral {
        /// Index of the first offending entry of ξ.
        index: usize,
    },
    /// The input bounds given to an outer loop with integral action are not ordered
    /// (u_min > u_max) or one of them is NaN.
    InvalidInputBounds {
        /// Index of the first offending input.
        index: usize,
    },
}

impl core::fmt::Display for FeedbackError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FeedbackError::SingularDecoupling {
                det,
                ratio,
                tolerance,
            } => write!(
                f,
                "decoupling matrix is singular here: det A(x) = {det:e}, relative to the magnitudes of its \
                 entries {:e} < {tolerance:e}",
                ratio.abs(),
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
            FeedbackError::NonFiniteNormalForm { index } => {
                write!(
                    f,
                    "normal-form coordinate z{index} is not finite at this state"
                )
            }
            FeedbackError::NonFiniteVirtualInput { index } => {
                write!(f, "the outer loop's virtual input v{index} is not finite")
            }
            FeedbackError::InvalidTimeStep { dt } => {
                write!(
                    f,
                    "time step {dt} of the integral action is not finite and positive"
                )
            }
            FeedbackError::NonFiniteIntegral { index } => {
                write!(f, "the integrated tracking error ξ{index} is not finite")
            }
            FeedbackError::InvalidInputBounds { index } => {
                write!(
                    f,
                    "the bounds of input {index} are NaN or not ordered (u_min > u_max)"
                )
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

/// The magnitude of entry `(i, j)` used by [`solve_decoupling`]: the larger of |a_ij| and the
/// bound s_ij the generated code computes from the terms of a_ij (|c| + Σ|k||t| for a sum,
/// 1 + |x| for a state, 1 for sin/cos/tanh, …), so a value that is small only because its
/// terms cancel, or because cos(π/2) rounds to 6e-17, is seen as small.
#[inline]
fn entry_magnitude<T: Real>(a: T, s: T) -> T {
    let a = a.abs();
    let s = s.abs();
    if s > a { s } else { a }
}

/// Solves the m×m system A u = w in place (row-major `a`, `w` overwritten by u) for a
/// feedback-linearising law, with the one singularity rule used both at compile time (at the
/// operating point) and at run time: each row i of A (and w_i) is divided by ‖S_i‖₂, the norm
/// of the magnitudes S_ij = max(|a_ij|, `magnitude`_ij) of its entries, and the system is
/// refused when the determinant ρ of the scaled matrix has |ρ| < `tolerance`. ρ is scale-free (a
/// constant input gain of 1e-10 gives |ρ| = 1) and at most 1 by Hadamard's inequality; it is
/// small where A is singular relative to the size of the terms it is computed from.
///
/// `magnitude` has the m·m entries of S in the order of `a` (pass |a| itself, or an empty
/// slice, for the purely scale-relative test). Returns the solution in `w` or a
/// [`FeedbackError`] (then `w` holds no meaningful value); never NaN, never a panic.
pub fn solve_decoupling<T: Real>(
    a: &mut [T],
    magnitude: &[T],
    m: usize,
    w: &mut [T],
    tolerance: f64,
) -> Result<(), FeedbackError> {
    if a.len() < m * m || w.len() < m || !(magnitude.is_empty() || magnitude.len() >= m * m) {
        return Err(FeedbackError::NonFiniteResult);
    }
    if a[..m * m]
        .iter()
        .chain(w[..m].iter())
        .chain(magnitude.iter())
        .any(|v| !v.is_finite())
    {
        return Err(FeedbackError::NonFiniteResult);
    }
    // Row scaling D⁻¹A u = D⁻¹w keeps the solution; det(D⁻¹A) is the ratio ρ, without the
    // overflow of forming det A and Π‖S_i‖ apart. `log_scale` keeps Π‖S_i‖ for the report.
    let mut log_scale = 0.0f64;
    for i in 0..m {
        let mut big = T::zero();
        for j in 0..m {
            let s = entry_magnitude(
                a[i * m + j],
                magnitude.get(i * m + j).copied().unwrap_or(T::zero()),
            );
            if s > big {
                big = s;
            }
        }
        if big == T::zero() {
            return Err(FeedbackError::SingularDecoupling {
                det: 0.0,
                ratio: 0.0,
                tolerance,
            });
        }
        // ‖S_i‖₂ computed on S_i / max_j S_ij (no overflow, no underflow).
        let mut sum = T::zero();
        for j in 0..m {
            let s = entry_magnitude(
                a[i * m + j],
                magnitude.get(i * m + j).copied().unwrap_or(T::zero()),
            ) / big;
            sum += s * s;
        }
        let norm = big * sum.sqrt();
        log_scale += num_traits::Float::ln(norm.to_f64_lossless());
        for j in 0..m {
            a[i * m + j] /= norm;
        }
        w[i] /= norm;
    }
    let ratio = match crate::linalg::solve_in_place(a, m, w, 1) {
        Ok(det) => det.to_f64_lossless(),
        Err(crate::linalg::LinalgError::Singular) => 0.0,
        Err(_) => return Err(FeedbackError::NonFiniteResult),
    };
    // A NaN ratio compares false: refused too.
    let accepted = ratio.abs() >= tolerance;
    if !accepted {
        return Err(FeedbackError::SingularDecoupling {
            det: ratio * num_traits::Float::exp(log_scale),
            ratio,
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
        solve_decoupling(&mut a, &[], 2, &mut w, 1e-9).unwrap();
        assert!((w[0] - 0.8).abs() < 1e-12 && (w[1] - 1.4).abs() < 1e-12);
        let mut a = [1.0, 2.0, 2.0, 4.0];
        let mut w = [1.0, 1.0];
        assert!(matches!(
            solve_decoupling(&mut a, &[], 2, &mut w, 1e-9),
            Err(FeedbackError::SingularDecoupling { .. })
        ));
        // 1e-12 computed from terms of magnitude 1 (a state near 0, a cancellation): refused.
        let mut a = [1.0e-12_f64];
        let mut w = [1.0];
        assert!(matches!(
            solve_decoupling(&mut a, &[1.0], 1, &mut w, 1e-9),
            Err(FeedbackError::SingularDecoupling { ratio, .. }) if (ratio - 1e-12).abs() < 1e-24
        ));
        let mut a = [1.0e-6_f64];
        let mut w = [1.0];
        assert!(solve_decoupling(&mut a, &[1.0], 1, &mut w, 1e-9).is_ok());
        assert!((w[0] - 1.0e6).abs() < 1e-3);
        // Large entries, tiny relative determinant: refused although |det| is large.
        let mut a = [1.0e6_f64, 1.0e6, 1.0e6, 1.0e6 + 1.0e-5];
        let mut w = [1.0, 1.0];
        assert!(solve_decoupling(&mut a, &[], 2, &mut w, 1e-9).is_err());
        let mut a = [f64::NAN];
        assert_eq!(
            solve_decoupling(&mut a, &[], 1, &mut w, 1e-9),
            Err(FeedbackError::NonFiniteResult)
        );
    }

    #[test]
    fn the_rule_is_relative_to_the_magnitudes() {
        // A constant input gain of 1e-10 (its own magnitude): accepted, u = v / 1e-10.
        let mut a = [1.0e-10_f64];
        let mut w = [2.0];
        solve_decoupling(&mut a, &[1.0e-10], 1, &mut w, 1e-9).unwrap();
        assert!((w[0] - 2.0e10).abs() < 1e-2);
        // Diagonal 1e-10 gains for two inputs: det 1e-20, ratio 1.
        let mut a = [1.0e-10_f64, 0.0, 0.0, 1.0e-10];
        let mut w = [1.0, 1.0];
        solve_decoupling(&mut a, &[], 2, &mut w, 1e-9).unwrap();
        assert!((w[0] - 1.0e10).abs() < 1e-3 && (w[1] - 1.0e10).abs() < 1e-3);
        // a·cos(π/2) = a·6e-17 with magnitude |a|: refused for any a.
        for scale in [1e-8, 1.0, 1e8] {
            let c = core::f64::consts::FRAC_PI_2.cos() * scale;
            let mut a = [c];
            let mut w = [1.0];
            assert!(matches!(
                solve_decoupling(&mut a, &[scale], 1, &mut w, 1e-9),
                Err(FeedbackError::SingularDecoupling { .. })
            ));
        }
        // Entries near the overflow threshold: the ratio is formed without overflow.
        let mut a = [1.0e300_f64, 0.0, 0.0, 1.0e300];
        let mut w = [1.0e300, 2.0e300];
        solve_decoupling(&mut a, &[], 2, &mut w, 1e-9).unwrap();
        assert!((w[0] - 1.0).abs() < 1e-12 && (w[1] - 2.0).abs() < 1e-12);
        // A magnitude that is not finite is refused, never NaN.
        let mut a = [1.0_f64];
        assert_eq!(
            solve_decoupling(&mut a, &[f64::INFINITY], 1, &mut w, 1e-9),
            Err(FeedbackError::NonFiniteResult)
        );
        // f32: the same rule.
        let mut a = [1.0e-10_f32];
        let mut w = [1.0_f32];
        solve_decoupling(&mut a, &[1.0e-10], 1, &mut w, 1e-9).unwrap();
        let mut a = [1.0e-10_f32];
        assert!(solve_decoupling(&mut a, &[1.0], 1, &mut w, 1e-9).is_err());
    }
}
