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

/// [`dot`] of a row of width `K` (a compile-time constant) with `x`: the same four partial
/// sums combined in the same order, then the remainder in order, so bit-identical to `dot`.
#[inline(always)]
fn dot_k<T: Real, const K: usize>(row: &[T; K], x: &[T; K]) -> T {
    let mut acc = [T::zero(); 4];
    for l in 0..K / 4 * 4 {
        acc[l % 4] += row[l] * x[l];
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for l in K / 4 * 4..K {
        s += row[l] * x[l];
    }
    s
}

/// `f(i, dot(row i of m, x))` for the first `rows` rows of the row-major `m` (width `k`), in
/// order; each value bit-identical to [`dot`]. For widths up to 16 (every parameter vector of
/// the emitted MPC problems) the row loop is compiled for that width (x kept in registers, no
/// per-row loop overhead); wider rows take [`dot`]. Rows beyond `m` or widths beyond `x` are
/// not visited.
#[inline]
pub fn row_dots<T: Real, F: FnMut(usize, T)>(m: &[T], k: usize, x: &[T], rows: usize, f: F) {
    row_dots_where(m, k, x, rows, |_| false, f)
}

/// [`row_dots`] for the rows `skip` leaves (`skip(i)` true: row i is not computed).
#[inline]
pub fn row_dots_where<T: Real, S: Fn(usize) -> bool, F: FnMut(usize, T)>(
    m: &[T],
    k: usize,
    x: &[T],
    rows: usize,
    skip: S,
    mut f: F,
) {
    let next = |mut i: usize| {
        while i < rows && skip(i) {
            i += 1;
        }
        i
    };
    let first = next(0);
    row_dots_by(m, k, x, rows, first, |i, s| {
        f(i, s);
        next(i + 1)
    });
}

/// The rows of [`row_dots`] visited from `first` on in the order `f` gives: `f(i, dot(row i,
/// x))` returns the next row to visit (a row after i; at or beyond `rows`: stop), so a caller
/// that forms several entries from one product steps over them without testing each.
#[inline]
pub fn row_dots_by<T: Real, F: FnMut(usize, T) -> usize>(
    m: &[T],
    k: usize,
    x: &[T],
    rows: usize,
    first: usize,
    f: F,
) {
    macro_rules! widths {
        ($($k:literal)*) => {
            match k {
                $($k => row_dots_k::<T, F, $k>(m, x, rows, first, f),)*
                _ => {
                    let mut f = f;
                    if k > 0 && x.len() >= k {
                        let rows = rows.min(m.len() / k);
                        let mut i = first;
                        while i < rows {
                            i = f(i, dot(&m[i * k..(i + 1) * k], &x[..k])).max(i + 1);
                        }
                    } else if k == 0 {
                        let mut i = first;
                        while i < rows {
                            i = f(i, T::zero()).max(i + 1);
                        }
                    }
                }
            }
        };
    }
    widths!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
}

#[inline(always)]
fn row_dots_k<T: Real, F: FnMut(usize, T) -> usize, const K: usize>(
    m: &[T],
    x: &[T],
    rows: usize,
    first: usize,
    mut f: F,
) {
    let Some(x) = x.first_chunk::<K>() else {
        return;
    };
    let chunks = m.as_chunks::<K>().0;
    let rows = rows.min(chunks.len());
    let mut i = first;
    while i < rows {
        i = f(i, dot_k(&chunks[i], x)).max(i + 1);
    }
}

/// `out = a·b` for row-major `a` (r×k) and `b` (k×c); `out` is r×c (overwritten). Terms with a
/// zero entry of `a` are skipped (exactly, as they contribute nothing).
pub fn matmul<T: Real>(a: &[T], b: &[T], r: usize, k: usize, c: usize, out: &mut [T]) {
    for i in 0..r {
        let row = &mut out[i * c..(i + 1) * c];
        for x in row.iter_mut() {
            *x = T::zero();
        }
        for l in 0..k {
            let ail = a[i * k + l];
            if ail == T::zero() {
                continue;
            }
            let brow = &b[l * c..(l + 1) * c];
            for (o, bv) in row.iter_mut().zip(brow) {
                *o += ail * *bv;
            }
        }
    }
}

/// Solves `A X = B` in place by Gaussian elimination with partial pivoting, for `k`
/// right-hand sides (`k = 1`: a vector).
///
/// `a` is `n × n` (destroyed: it holds the eliminated factor afterwards, the multipliers below
/// the diagonal); `b` is `n × k` row-major, overwritten by X. Returns `det(A)`, so the caller
/// can refuse a nearly singular system with its own tolerance (for example the decoupling
/// matrix of a feedback-linearising law).
pub fn solve_in_place<T: Real>(
    a: &mut [T],
    n: usize,
    b: &mut [T],
    k: usize,
) -> Result<T, LinalgError> {
    if a.len() < n * n || b.len() < n * k {
        return Err(LinalgError::Dimension);
    }
    if a[..n * n]
        .iter()
        .chain(b[..n * k].iter())
        .any(|v| !v.is_finite())
    {
        return Err(LinalgError::NonFinite);
    }
    let mut det = T::one();
    for c in 0..n {
        // Partial pivoting: the largest entry of column c at or below the diagonal.
        let mut p = c;
        let mut best = a[c * n + c].abs();
        for i in c + 1..n {
            let v = a[i * n + c].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == T::zero() {
            return Err(LinalgError::Singular);
        }
        if p != c {
            for j in 0..n {
                a.swap(c * n + j, p * n + j);
            }
            for j in 0..k {
                b.swap(c * k + j, p * k + j);
            }
            det = -det;
        }
        let pivot = a[c * n + c];
        det *= pivot;
        for i in c + 1..n {
            let l = a[i * n + c] / pivot;
            a[i * n + c] = l;
            for j in c + 1..n {
                let v = a[c * n + j];
                a[i * n + j] -= l * v;
            }
            for j in 0..k {
                let v = b[c * k + j];
                b[i * k + j] -= l * v;
            }
        }
    }
    // Back substitution.
    for c in (0..n).rev() {
        let d = a[c * n + c];
        for j in 0..k {
            let mut s = b[c * k + j];
            for l in c + 1..n {
                s -= a[c * n + l] * b[l * k + j];
            }
            b[c * k + j] = s / d;
        }
    }
    if b[..n * k].iter().any(|v| !v.is_finite()) {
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

/// A seeded xorshift generator of values uniform in [−0.5, 0.5), for the unit tests.
#[cfg(test)]
pub(crate) fn test_uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `row_dots` is one `dot` per row, bit for bit, for every width up to 20 (the widths
    /// compiled per width and the generic one; the four partial sums with and without a
    /// remainder).
    #[test]
    fn row_dots_are_dot() {
        let mut next = test_uniform(0x9e37_79b9_7f4a_7c15);
        for n in 0..20 {
            let x: Vec<f64> = (0..n).map(|_| next()).collect();
            let rows = 3;
            let m: Vec<f64> = (0..rows * n).map(|_| next()).collect();
            let mut got = vec![f64::NAN; rows];
            row_dots(&m, n, &x, rows, |i, s| got[i] = s);
            for (i, g) in got.iter().enumerate() {
                assert_eq!(
                    g.to_bits(),
                    dot(&m[i * n..(i + 1) * n], &x).to_bits(),
                    "n = {n}"
                );
            }
        }
    }

    #[test]
    fn solve_with_pivoting_and_determinant() {
        // A row swap is needed: a[0][0] = 0.
        let mut a: [f64; 9] = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0];
        let x: [f64; 3] = [1.0, -2.0, 0.5];
        let mut b = [2.0 * x[1] + x[2], x[0] + x[1], 2.0 * x[0] + 3.0 * x[2]];
        let det = solve_in_place(&mut a, 3, &mut b, 1).unwrap();
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
        // det = 0*(3-0) - 2*(3-0) + 1*(0-2) = -8
        assert!((det + 8.0).abs() < 1e-14, "{det}");
    }

    #[test]
    fn several_right_hand_sides_are_the_single_solves() {
        // X of A X = B column by column, bit for bit, and the same determinant.
        let a0: [f64; 9] = [0.0, 2.0, 1.0, 1.0, 1.0e-3, 0.0, 2.0, 0.3, 3.0];
        let b0: [f64; 6] = [1.0, -0.5, 0.25, 2.0, -3.0, 0.125];
        let (mut a, mut b) = (a0, b0);
        let det = solve_in_place(&mut a, 3, &mut b, 2).unwrap();
        for j in 0..2 {
            let mut a1 = a0;
            let mut b1 = [b0[j], b0[2 + j], b0[4 + j]];
            let det1 = solve_in_place(&mut a1, 3, &mut b1, 1).unwrap();
            assert_eq!(det1.to_bits(), det.to_bits());
            for i in 0..3 {
                assert_eq!(b1[i].to_bits(), b[i * 2 + j].to_bits());
            }
        }
        let mut out = [0.0; 6];
        matmul(&a0, &b, 3, 3, 2, &mut out);
        for (o, e) in out.iter().zip(&b0) {
            assert!((o - e).abs() < 1e-12, "{out:?}");
        }
    }

    #[test]
    fn singular_and_short_and_nan_are_errors() {
        let mut a = [1.0, 2.0, 2.0, 4.0];
        let mut b = [1.0, 2.0];
        assert_eq!(
            solve_in_place(&mut a, 2, &mut b, 1),
            Err(LinalgError::Singular)
        );
        let mut a = [1.0, 2.0, 2.0];
        assert_eq!(
            solve_in_place(&mut a, 2, &mut b, 1),
            Err(LinalgError::Dimension)
        );
        let mut a = [1.0, f64::NAN, 2.0, 4.0];
        assert_eq!(
            solve_in_place(&mut a, 2, &mut b, 1),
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
