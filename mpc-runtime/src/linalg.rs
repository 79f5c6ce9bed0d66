//! Dense linear algebra on row-major slices, allocation-free.
//!
//! Matrices are `&[T]` in row-major order with explicit dimensions; `a[i * n + j]` is row `i`,
//! column `j`. Every function checks the slice lengths and returns an error instead of panicking.

use crate::Real;

/// Why a dense linear-algebra routine could not finish.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinalgError {
    /// A slice is shorter than the dimensions say.
    Dimension,
    /// A pivot is exactly zero: the matrix is singular.
    Singular,
    /// The matrix is not (numerically) positive definite.
    NotPositiveDefinite,
    /// The data contains NaN or an infinity.
    NonFinite,
}

impl core::fmt::Display for LinalgError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            LinalgError::Dimension => "slice shorter than its dimensions",
            LinalgError::Singular => "matrix is singular",
            LinalgError::NotPositiveDefinite => "matrix is not positive definite",
            LinalgError::NonFinite => "data is not finite",
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for LinalgError {}

/// The dot product of the common length of `a` and `b`, with four accumulators so that the
/// loop vectorises without fast-math (used by the QP solver and the row screen).
#[inline]
pub fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [T::zero(); 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += *x * *y;
    }
    s
}

/// Solves `A x = b` in place by Gaussian elimination with partial pivoting.
///
/// `a` is `n × n` (destroyed: it holds the eliminated factor afterwards); `b` is the right-hand
/// side of length `n`, overwritten by `x`. Returns `det(A)`, so the
/// caller can refuse a nearly singular system with its own tolerance (for example the decoupling
/// matrix of a feedback-linearising law).
pub fn solve_in_place<T: Real>(a: &mut [T], n: usize, b: &mut [T]) -> Result<T, LinalgError> {
    if a.len() < n * n || b.len() < n {
        return Err(LinalgError::Dimension);
    }
    if a[..n * n]
        .iter()
        .chain(b[..n].iter())
        .any(|v| !v.is_finite())
    {
        return Err(LinalgError::NonFinite);
    }
    let mut det = T::one();
    for k in 0..n {
        // Partial pivoting: the largest entry of column k at or below the diagonal.
        let mut p = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == T::zero() {
            return Err(LinalgError::Singular);
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
            b.swap(k, p);
            det = -det;
        }
        let pivot = a[k * n + k];
        det *= pivot;
        for i in k + 1..n {
            let l = a[i * n + k] / pivot;
            a[i * n + k] = l;
            for j in k + 1..n {
                let akj = a[k * n + j];
                a[i * n + j] -= l * akj;
            }
            let bk = b[k];
            b[i] -= l * bk;
        }
    }
    // Back substitution.
    for k in (0..n).rev() {
        let mut s = b[k];
        for j in k + 1..n {
            s -= a[k * n + j] * b[j];
        }
        b[k] = s / a[k * n + k];
    }
    if b[..n].iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    Ok(det)
}

/// Cholesky factorisation `A = L Lᵀ` in place: on success the lower triangle of `a` holds `L`
/// and the strict upper triangle is zeroed.
pub fn cholesky_in_place<T: Real>(a: &mut [T], n: usize) -> Result<(), LinalgError> {
    if a.len() < n * n {
        return Err(LinalgError::Dimension);
    }
    if a[..n * n].iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d <= T::zero() || !d.is_finite() {
            return Err(LinalgError::NotPositiveDefinite);
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
        for i in 0..j {
            a[i * n + j] = T::zero();
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place with the factor from [`cholesky_in_place`].
pub fn cholesky_solve<T: Real>(l: &[T], n: usize, b: &mut [T]) -> Result<(), LinalgError> {
    if l.len() < n * n || b.len() < n {
        return Err(LinalgError::Dimension);
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_with_pivoting_and_determinant() {
        // A row swap is needed: a[0][0] = 0.
        let mut a: [f64; 9] = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0];
        let x: [f64; 3] = [1.0, -2.0, 0.5];
        let mut b = [2.0 * x[1] + x[2], x[0] + x[1], 2.0 * x[0] + 3.0 * x[2]];
        let det = solve_in_place(&mut a, 3, &mut b).unwrap();
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
        // det = 0*(3-0) - 2*(3-0) + 1*(0-2) = -8
        assert!((det + 8.0).abs() < 1e-14, "{det}");
    }

    #[test]
    fn singular_and_short_and_nan_are_errors() {
        let mut a = [1.0, 2.0, 2.0, 4.0];
        let mut b = [1.0, 2.0];
        assert_eq!(
            solve_in_place(&mut a, 2, &mut b),
            Err(LinalgError::Singular)
        );
        let mut a = [1.0, 2.0, 2.0];
        assert_eq!(
            solve_in_place(&mut a, 2, &mut b),
            Err(LinalgError::Dimension)
        );
        let mut a = [1.0, f64::NAN, 2.0, 4.0];
        assert_eq!(
            solve_in_place(&mut a, 2, &mut b),
            Err(LinalgError::NonFinite)
        );
    }

    #[test]
    fn cholesky_round_trip() {
        let a0: [f64; 9] = [4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0];
        let mut l = a0;
        cholesky_in_place(&mut l, 3).unwrap();
        let x: [f64; 3] = [0.3, -1.0, 2.0];
        let mut b = [0.0f64; 3];
        for i in 0..3 {
            for j in 0..3 {
                b[i] += a0[i * 3 + j] * x[j];
            }
        }
        cholesky_solve(&l, 3, &mut b).unwrap();
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-13);
        }
        let mut bad = [1.0, 2.0, 2.0, 1.0];
        assert_eq!(
            cholesky_in_place(&mut bad, 2),
            Err(LinalgError::NotPositiveDefinite)
        );
    }
}
