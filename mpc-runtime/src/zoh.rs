//! Zero-order-hold discretisation of a continuous model, ẋ = A_c x + B_c u → (2.112).
//!
//! With the input held constant over one sample time `ts`,
//! `exp([[A_c, B_c], [0, 0]]·ts) = [[A, B], [0, I]]`, so one matrix exponential of the augmented
//! `(n+m)×(n+m)` matrix gives both A and B. The exponential is computed by scaling and squaring
//! with the diagonal (6, 6) Padé approximant (Moler & Van Loan, "Nineteen dubious ways", method 3):
//! the matrix is scaled by 2⁻ʲ until its 1-norm is at most ½, where the approximant's relative
//! error is below 1e-16, and the result is squared j times.
//!
//! Row-major slices, caller-provided workspace, no heap, generic over [`Real`].

use crate::Real;
use crate::linalg::{LinalgError, matmul, solve_in_place};

/// Length of the workspace [`zoh`] needs for `n` states and `m` inputs.
pub const fn zoh_work_len(n: usize, m: usize) -> usize {
    let s = n + m;
    s * s + expm_work_len(s) + s * s
}

/// Length of the workspace [`expm`] needs for an `s×s` matrix.
pub const fn expm_work_len(s: usize) -> usize {
    4 * s * s
}

/// Why a discretisation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZohError {
    /// A slice is shorter than the dimensions say.
    Dimension,
    /// The data or the sample time is NaN or infinite, or the sample time is not positive.
    NonFinite,
    /// The Padé denominator was singular (cannot happen for a finite matrix of 1-norm ≤ ½).
    Singular,
}

impl core::fmt::Display for ZohError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ZohError::Dimension => "slice shorter than its dimensions",
            ZohError::NonFinite => "model or sample time is not finite (or ts ≤ 0)",
            ZohError::Singular => "Padé denominator is singular",
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ZohError {}

impl From<LinalgError> for ZohError {
    fn from(e: LinalgError) -> Self {
        match e {
            LinalgError::Dimension => ZohError::Dimension,
            LinalgError::NonFinite => ZohError::NonFinite,
            _ => ZohError::Singular,
        }
    }
}

/// The matrix exponential `out = exp(a)` of an `s×s` row-major matrix, by scaling and squaring
/// with the (6, 6) Padé approximant. `work` has [`expm_work_len`] elements.
pub fn expm<T: Real>(a: &[T], s: usize, out: &mut [T], work: &mut [T]) -> Result<(), ZohError> {
    let ss = s * s;
    if a.len() < ss || out.len() < ss || work.len() < expm_work_len(s) {
        return Err(ZohError::Dimension);
    }
    if a[..ss].iter().any(|v| !v.is_finite()) {
        return Err(ZohError::NonFinite);
    }
    let (x, rest) = work.split_at_mut(ss);
    let (pw, rest) = rest.split_at_mut(ss);
    let (num, rest) = rest.split_at_mut(ss);
    let (den, _) = rest.split_at_mut(ss);
    // 1-norm (largest column sum of magnitudes).
    let mut norm = T::zero();
    for j in 0..s {
        let mut c = T::zero();
        for i in 0..s {
            c += a[i * s + j].abs();
        }
        norm = norm.max(c);
    }
    // Scale by 2^-j so that ‖a/2^j‖₁ ≤ ½.
    let half = T::lit(0.5);
    let mut j = 0u32;
    let mut scale = T::one();
    while norm * scale > half {
        scale *= half;
        j += 1;
        if j > 1100 {
            return Err(ZohError::NonFinite);
        }
    }
    for i in 0..ss {
        x[i] = a[i] * scale;
    }
    // Padé coefficients c_k = c_{k-1} (q-k+1) / (k (2q-k+1)), q = 6.
    const Q: usize = 6;
    for i in 0..ss {
        num[i] = T::zero();
        den[i] = T::zero();
        pw[i] = T::zero();
    }
    for i in 0..s {
        num[i * s + i] = T::one();
        den[i * s + i] = T::one();
        pw[i * s + i] = T::one();
    }
    let mut c = 1.0f64;
    for k in 1..=Q {
        c = c * (Q - k + 1) as f64 / (k * (2 * Q - k + 1)) as f64;
        // pw ← pw · x (into out as scratch, then copy back).
        matmul(pw, x, s, s, s, out);
        pw[..ss].copy_from_slice(&out[..ss]);
        let ck = T::lit(c);
        let sign = if k % 2 == 0 { ck } else { -ck };
        for i in 0..ss {
            num[i] += ck * pw[i];
            den[i] += sign * pw[i];
        }
    }
    // r = den⁻¹ num.
    solve_in_place(den, s, num, s)?;
    // Square j times.
    let (r, tmp) = (num, pw);
    for _ in 0..j {
        matmul(r, r, s, s, s, tmp);
        r[..ss].copy_from_slice(&tmp[..ss]);
    }
    out[..ss].copy_from_slice(&r[..ss]);
    if out[..ss].iter().any(|v| !v.is_finite()) {
        return Err(ZohError::NonFinite);
    }
    Ok(())
}

/// Zero-order hold: `A = e^{A_c ts}`, `B = ∫₀^{ts} e^{A_c τ} dτ B_c`, the discrete model (2.112)
/// of ẋ = A_c x + B_c u with u held constant over each sample.
///
/// `ac` is n×n, `bc` n×m, `ad` n×n and `bd` n×m (outputs), `work` [`zoh_work_len`]`(n, m)`.
#[allow(clippy::too_many_arguments)]
pub fn zoh<T: Real>(
    ac: &[T],
    bc: &[T],
    n: usize,
    m: usize,
    ts: T,
    ad: &mut [T],
    bd: &mut [T],
    work: &mut [T],
) -> Result<(), ZohError> {
    let s = n + m;
    if ac.len() < n * n
        || bc.len() < n * m
        || ad.len() < n * n
        || bd.len() < n * m
        || work.len() < zoh_work_len(n, m)
    {
        return Err(ZohError::Dimension);
    }
    if !ts.is_finite() || ts <= T::zero() {
        return Err(ZohError::NonFinite);
    }
    let (aug, rest) = work.split_at_mut(s * s);
    let (ework, rest) = rest.split_at_mut(expm_work_len(s));
    let (e, _) = rest.split_at_mut(s * s);
    for v in aug.iter_mut() {
        *v = T::zero();
    }
    for i in 0..n {
        for j in 0..n {
            aug[i * s + j] = ac[i * n + j] * ts;
        }
        for j in 0..m {
            aug[i * s + n + j] = bc[i * m + j] * ts;
        }
    }
    expm(aug, s, e, ework)?;
    for i in 0..n {
        for j in 0..n {
            ad[i * n + j] = e[i * s + j];
        }
        for j in 0..m {
            bd[i * m + j] = e[i * s + n + j];
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_of_rotation_and_nilpotent() {
        // exp([[0, t], [-t, 0]]) = [[cos t, sin t], [-sin t, cos t]], t = 3 (needs scaling).
        let t = 3.0f64;
        let a = [0.0, t, -t, 0.0];
        let mut e = [0.0; 4];
        let mut w = [0.0; 16];
        expm(&a, 2, &mut e, &mut w).unwrap();
        let want = [t.cos(), t.sin(), -t.sin(), t.cos()];
        for i in 0..4 {
            assert!((e[i] - want[i]).abs() < 1e-14, "{e:?}");
        }
        // Double integrator: A = [[1, ts], [0, 1]], B = [ts²/2, ts].
        let (mut ad, mut bd) = ([0.0f64; 4], [0.0f64; 2]);
        let mut w = [0.0; zoh_work_len(2, 1)];
        zoh(
            &[0.0, 1.0, 0.0, 0.0],
            &[0.0, 1.0],
            2,
            1,
            0.1,
            &mut ad,
            &mut bd,
            &mut w,
        )
        .unwrap();
        let want_a = [1.0, 0.1, 0.0, 1.0];
        let want_b = [0.005, 0.1];
        for i in 0..4 {
            assert!((ad[i] - want_a[i]).abs() < 1e-15);
        }
        for i in 0..2 {
            assert!((bd[i] - want_b[i]).abs() < 1e-15);
        }
        // f32 works too.
        let (mut ad, mut bd) = ([0.0f32; 4], [0.0f32; 2]);
        let mut w = [0.0f32; zoh_work_len(2, 1)];
        zoh(
            &[0.0, 1.0, 0.0, 0.0],
            &[0.0, 1.0],
            2,
            1,
            0.1,
            &mut ad,
            &mut bd,
            &mut w,
        )
        .unwrap();
        assert!((bd[0] - 0.005).abs() < 1e-7);
    }

    #[test]
    fn bad_input_is_an_error() {
        let (mut ad, mut bd) = ([0.0; 1], [0.0; 1]);
        let mut w = [0.0; zoh_work_len(1, 1)];
        assert_eq!(
            zoh(&[f64::NAN], &[1.0], 1, 1, 0.1, &mut ad, &mut bd, &mut w),
            Err(ZohError::NonFinite)
        );
        assert_eq!(
            zoh(&[1.0], &[1.0], 1, 1, -0.1, &mut ad, &mut bd, &mut w),
            Err(ZohError::NonFinite)
        );
        assert_eq!(
            zoh(&[1.0], &[1.0], 1, 1, 0.1, &mut ad, &mut bd, &mut w[..2]),
            Err(ZohError::Dimension)
        );
        // 1/(s - 10) at ts = 0.1: a = e, b = (e - 1)/10.
        zoh(&[10.0], &[1.0], 1, 1, 0.1, &mut ad, &mut bd, &mut w).unwrap();
        assert!((ad[0] - 1f64.exp()).abs() < 1e-14);
        assert!((bd[0] - (1f64.exp() - 1.0) / 10.0).abs() < 1e-15);
    }
}
