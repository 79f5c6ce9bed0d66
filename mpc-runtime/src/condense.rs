//! Condensing: the MPC problem (2.111)–(2.115) on the model (2.112) written as a QP (2.116) in
//! the input sequence U = [u(0); …; u(N−1)] (2.129) alone.
//!
//! The states are eliminated with the prediction X = Ā x(0) + B̄ U (2.131), the cost becomes
//! ½ UᵀHU + FᵀU with H = 2(B̄ᵀQ̄B̄ + R̄) (2.135) and F = F_x x(0) (2.136), and bounds on states
//! or outputs become rows W U ≤ v (2.118) whose right-hand side is affine in x(0).
//!
//! # Two indexings
//!
//! - [`Indexing::Seed`], the seed's (2.127)–(2.132): X = x(0..N−1), Ā = [I; A; …; A^{N−1}],
//!   B̄ with a zero first block row, no terminal weight. Since x(N) is not in X, **u(N−1) only
//!   appears in its own weight uᵀ(N−1)Ru(N−1)**: it is always 0 at the optimum without
//!   constraints, and the last block row of F_x is zero.
//! - [`Indexing::Terminal`], the usual one: X = x(1..N), Ā = [A; …; A^N], B̄ block lower
//!   triangular with B on its diagonal, Q̄ = diag(Q, …, Q, P) with the terminal weight P last.
//!
//! Both give the same H and F_x for the cost Σ_{k=0}^{N−1}(x_kᵀQx_k + u_kᵀRu_k) + x_NᵀPx_N up
//! to the constant x(0)ᵀQx(0) (the seed's is the case P = 0), so [`cost`] computes from the
//! prediction of x(1..N) ([`prediction`]) in both cases; [`condensed_ab`] gives Ā, B̄ in the
//! indexing asked for.
//!
//! The stage cost may have a cross term 2xᵀSu (used for reference terms on an augmented state
//! and for prestabilisation). All matrices are row-major slices; no heap; generic over [`Real`].

use crate::Real;
use crate::qp::NO_BOUND;

/// Which states the stacked vector X of (2.127) holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Indexing {
    /// The seed's X = x(0..N−1) (2.127), no terminal weight; u(N−1) is left unused.
    Seed,
    /// X = x(1..N) with a terminal weight P on x(N).
    Terminal,
}

/// Why condensing failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CondenseError {
    /// A slice is shorter than the dimensions say, or the horizon is 0.
    Dimension,
    /// The data is not finite, or the predicted matrices overflowed.
    NonFinite,
}

impl core::fmt::Display for CondenseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            CondenseError::Dimension => "slice shorter than its dimensions (or horizon 0)",
            CondenseError::NonFinite => "data not finite, or the prediction overflowed",
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for CondenseError {}

fn finite<T: Real>(s: &[T]) -> bool {
    s.iter().all(|v| v.is_finite())
}

/// The prediction of x(1..N) from x(0) and U: `sx` (N·n × n) holds [A; A²; …; A^N] and `su`
/// (N·n × N·m) the block lower-triangular [B 0 …; AB B 0 …; …; A^{N−1}B … B], so that
/// x(k) = (block row k−1 of sx)·x(0) + (block row k−1 of su)·U — the rows of (2.130) below
/// its first.
#[allow(clippy::too_many_arguments)]
pub fn prediction<T: Real>(
    a: &[T],
    b: &[T],
    n: usize,
    m: usize,
    horizon: usize,
    sx: &mut [T],
    su: &mut [T],
) -> Result<(), CondenseError> {
    let (nn, nm) = (horizon * n, horizon * m);
    if horizon == 0 || a.len() < n * n || b.len() < n * m || sx.len() < nn * n || su.len() < nn * nm
    {
        return Err(CondenseError::Dimension);
    }
    if !finite(&a[..n * n]) || !finite(&b[..n * m]) {
        return Err(CondenseError::NonFinite);
    }
    sx[..n * n].copy_from_slice(&a[..n * n]);
    for k in 1..horizon {
        // sx_k = A · sx_{k-1}
        for i in 0..n {
            for j in 0..n {
                let mut s = T::zero();
                for l in 0..n {
                    s += a[i * n + l] * sx[((k - 1) * n + l) * n + j];
                }
                sx[(k * n + i) * n + j] = s;
            }
        }
    }
    for v in su[..nn * nm].iter_mut() {
        *v = T::zero();
    }
    // Column block j (input u(j)): x(j+1) gets B, x(k+1) gets A^{k-j} B = A · (block of x(k)).
    for j in 0..horizon {
        for i in 0..n {
            for c in 0..m {
                su[(j * n + i) * nm + j * m + c] = b[i * m + c];
            }
        }
        for k in j + 1..horizon {
            for i in 0..n {
                for c in 0..m {
                    let mut s = T::zero();
                    for l in 0..n {
                        s += a[i * n + l] * su[((k - 1) * n + l) * nm + j * m + c];
                    }
                    su[(k * n + i) * nm + j * m + c] = s;
                }
            }
        }
    }
    if !finite(&sx[..nn * n]) || !finite(&su[..nn * nm]) {
        return Err(CondenseError::NonFinite);
    }
    Ok(())
}

/// Ā (N·n × n) and B̄ (N·n × N·m) of (2.131)–(2.132) in the given indexing, from the output of
/// [`prediction`].
#[allow(clippy::too_many_arguments)]
pub fn condensed_ab<T: Real>(
    sx: &[T],
    su: &[T],
    n: usize,
    m: usize,
    horizon: usize,
    indexing: Indexing,
    abar: &mut [T],
    bbar: &mut [T],
) -> Result<(), CondenseError> {
    let (nn, nm) = (horizon * n, horizon * m);
    if horizon == 0
        || sx.len() < nn * n
        || su.len() < nn * nm
        || abar.len() < nn * n
        || bbar.len() < nn * nm
    {
        return Err(CondenseError::Dimension);
    }
    match indexing {
        Indexing::Terminal => {
            abar[..nn * n].copy_from_slice(&sx[..nn * n]);
            bbar[..nn * nm].copy_from_slice(&su[..nn * nm]);
        }
        Indexing::Seed => {
            // First block row: x(0) = I x(0) + 0 U; then x(1..N-1).
            for v in abar[..n * n].iter_mut() {
                *v = T::zero();
            }
            for i in 0..n {
                abar[i * n + i] = T::one();
            }
            abar[n * n..nn * n].copy_from_slice(&sx[..(nn - n) * n]);
            for v in bbar[..n * nm].iter_mut() {
                *v = T::zero();
            }
            bbar[n * nm..nn * nm].copy_from_slice(&su[..(nn - n) * nm]);
        }
    }
    Ok(())
}

/// Length of the workspace [`cost`] needs.
pub const fn cost_work_len(n: usize, m: usize, horizon: usize) -> usize {
    horizon * n * horizon * m
}

/// H = 2(B̄ᵀQ̄B̄ + R̄) (2.135) and F_x (2.136), so that the cost
/// Σ_{k=0}^{N−1}(x_kᵀQx_k + u_kᵀRu_k + 2x_kᵀSu_k) + x_NᵀPx_N equals ½UᵀHU + (F_x x(0))ᵀU plus a
/// constant.
///
/// `sx`, `su` from [`prediction`]; `q` n×n, `r` m×m, `s` n×m (or `None`: no cross term), `p`
/// n×n (or `None`: no terminal weight, the seed's (2.111)); outputs `h` (N·m)², `f_x` N·m × n.
#[allow(clippy::too_many_arguments)]
pub fn cost<T: Real>(
    sx: &[T],
    su: &[T],
    q: &[T],
    r: &[T],
    s: Option<&[T]>,
    p: Option<&[T]>,
    n: usize,
    m: usize,
    horizon: usize,
    h: &mut [T],
    f_x: &mut [T],
    work: &mut [T],
) -> Result<(), CondenseError> {
    let (nn, nm) = (horizon * n, horizon * m);
    if horizon == 0
        || sx.len() < nn * n
        || su.len() < nn * nm
        || q.len() < n * n
        || r.len() < m * m
        || s.is_some_and(|s| s.len() < n * m)
        || p.is_some_and(|p| p.len() < n * n)
        || h.len() < nm * nm
        || f_x.len() < nm * n
        || work.len() < cost_work_len(n, m, horizon)
    {
        return Err(CondenseError::Dimension);
    }
    let two = T::lit(2.0);
    // Y = Q̄ S_u, block row k (state x(k+1)) weighted by Q, the last by P (or 0).
    let y = &mut work[..nn * nm];
    for k in 0..horizon {
        let wgt: Option<&[T]> = if k + 1 < horizon { Some(q) } else { p };
        for i in 0..n {
            for c in 0..nm {
                let mut acc = T::zero();
                if let Some(wm) = wgt {
                    for l in 0..n {
                        acc += wm[i * n + l] * su[(k * n + l) * nm + c];
                    }
                }
                y[(k * n + i) * nm + c] = acc;
            }
        }
    }
    // H = 2 (S_uᵀ Y + R̄); F_x = 2 Yᵀ S_x.
    for i in 0..nm {
        for j in 0..nm {
            let mut acc = T::zero();
            for l in 0..nn {
                acc += su[l * nm + i] * y[l * nm + j];
            }
            h[i * nm + j] = two * acc;
        }
        for j in 0..n {
            let mut acc = T::zero();
            for l in 0..nn {
                acc += y[l * nm + i] * sx[l * n + j];
            }
            f_x[i * n + j] = two * acc;
        }
    }
    for k in 0..horizon {
        for i in 0..m {
            for j in 0..m {
                h[(k * m + i) * nm + k * m + j] += two * r[i * m + j];
            }
        }
    }
    if let Some(s) = s {
        // Stage k ≥ 1: 2 x_kᵀ S u_k with x_k = S_x,k x0 + S_u,k U.
        for k in 1..horizon {
            let row0 = (k - 1) * n;
            for c in 0..nm {
                for j in 0..m {
                    // (S_u,kᵀ S)[c][j] = Σ_l su[row0+l][c] S[l][j]
                    let mut acc = T::zero();
                    for l in 0..n {
                        acc += su[(row0 + l) * nm + c] * s[l * m + j];
                    }
                    let v = two * acc;
                    h[c * nm + k * m + j] += v;
                    h[(k * m + j) * nm + c] += v;
                }
            }
            for j in 0..m {
                for c in 0..n {
                    let mut acc = T::zero();
                    for l in 0..n {
                        acc += s[l * m + j] * sx[(row0 + l) * n + c];
                    }
                    f_x[(k * m + j) * n + c] += two * acc;
                }
            }
        }
        // Stage 0: 2 x0ᵀ S u_0.
        for j in 0..m {
            for c in 0..n {
                f_x[j * n + c] += two * s[c * m + j];
            }
        }
    }
    // H is symmetric in exact arithmetic; make it so in floating point (the two triangles are
    // summed in different orders), as the factorisation checks symmetry.
    let half = T::lit(0.5);
    for i in 0..nm {
        for j in 0..i {
            let v = (h[i * nm + j] + h[j * nm + i]) * half;
            h[i * nm + j] = v;
            h[j * nm + i] = v;
        }
    }
    if !finite(&h[..nm * nm]) || !finite(&f_x[..nm * n]) {
        return Err(CondenseError::NonFinite);
    }
    Ok(())
}

fn bounded<T: Real>(b: T) -> bool {
    b.is_finite() && b.abs() < T::lit(NO_BOUND)
}

/// Number of rows [`bound_rows`] writes for `lo`/`hi` over `stages` stages: one per finite
/// bound (magnitude below 1e30) per stage.
pub fn count_bound_rows<T: Real>(lo: &[T], hi: &[T], stages: usize) -> usize {
    let per: usize =
        lo.iter().filter(|b| bounded(**b)).count() + hi.iter().filter(|b| bounded(**b)).count();
    per * stages
}

/// Rows of W U ≤ v (2.118) for bounds `lo ≤ C x(k) + D u(k) ≤ hi` at stages
/// `k = k_first..k_first + stages` (x(0) is the measured state, x(k ≥ 1) the prediction).
///
/// For each stage and each component i, a row for a finite `hi[i]` then for a finite `lo[i]`:
/// `(C S_u,k + D E_k) U ≤ hi − C S_x,k x(0)` and its negation. Writes `w` (rows × N·m),
/// `v0` (the constant part) and `v_x` (rows × n, the coefficient of x(0)), so that
/// v = v0 + v_x x(0). `c` is ny×n, `d` ny×m or `None`. Returns the number of rows written
/// ([`count_bound_rows`]).
#[allow(clippy::too_many_arguments)]
pub fn bound_rows<T: Real>(
    sx: &[T],
    su: &[T],
    c: &[T],
    d: Option<&[T]>,
    lo: &[T],
    hi: &[T],
    ny: usize,
    n: usize,
    m: usize,
    horizon: usize,
    k_first: usize,
    stages: usize,
    w: &mut [T],
    v0: &mut [T],
    v_x: &mut [T],
) -> Result<usize, CondenseError> {
    let nm = horizon * m;
    let rows = count_bound_rows(&lo[..ny.min(lo.len())], &hi[..ny.min(hi.len())], stages);
    if lo.len() < ny
        || hi.len() < ny
        || c.len() < ny * n
        || d.is_some_and(|d| d.len() < ny * m)
        || k_first + stages > horizon + 1
        || w.len() < rows * nm
        || v0.len() < rows
        || v_x.len() < rows * n
        || sx.len() < horizon * n * n
        || su.len() < horizon * n * nm
    {
        return Err(CondenseError::Dimension);
    }
    let mut r = 0;
    for k in k_first..k_first + stages {
        for i in 0..ny {
            for (upper, b) in [(true, hi[i]), (false, lo[i])] {
                if !bounded(b) {
                    continue;
                }
                let sign = if upper { T::one() } else { -T::one() };
                let wr = &mut w[r * nm..(r + 1) * nm];
                for v in wr.iter_mut() {
                    *v = T::zero();
                }
                let vx = &mut v_x[r * n..(r + 1) * n];
                if k == 0 {
                    for (j, v) in vx.iter_mut().enumerate() {
                        *v = -sign * c[i * n + j];
                    }
                } else {
                    let row0 = (k - 1) * n;
                    for (col, v) in wr.iter_mut().enumerate() {
                        let mut acc = T::zero();
                        for l in 0..n {
                            acc += c[i * n + l] * su[(row0 + l) * nm + col];
                        }
                        *v = sign * acc;
                    }
                    for (j, v) in vx.iter_mut().enumerate() {
                        let mut acc = T::zero();
                        for l in 0..n {
                            acc += c[i * n + l] * sx[(row0 + l) * n + j];
                        }
                        *v = -sign * acc;
                    }
                }
                if let Some(d) = d
                    && k < horizon
                {
                    for j in 0..m {
                        wr[k * m + j] += sign * d[i * m + j];
                    }
                }
                v0[r] = sign * b;
                r += 1;
            }
        }
    }
    Ok(r)
}

/// Number of rows [`rate_rows`] writes.
pub fn count_rate_rows<T: Real>(du_min: &[T], du_max: &[T], horizon: usize) -> usize {
    count_bound_rows(du_min, du_max, horizon)
}

/// Rows of W U ≤ v for the input-rate bounds `du_min ≤ u(k) − u(k−1) ≤ du_max`,
/// k = 0..N−1, where u(−1) is the input applied at the previous step. Writes `w`
/// (rows × N·m), `v0` and `v_u` (rows × m, the coefficient of u(−1)). Returns the row count.
#[allow(clippy::too_many_arguments)]
pub fn rate_rows<T: Real>(
    du_min: &[T],
    du_max: &[T],
    m: usize,
    horizon: usize,
    w: &mut [T],
    v0: &mut [T],
    v_u: &mut [T],
) -> Result<usize, CondenseError> {
    let nm = horizon * m;
    if du_min.len() < m || du_max.len() < m {
        return Err(CondenseError::Dimension);
    }
    let rows = count_rate_rows(&du_min[..m], &du_max[..m], horizon);
    if w.len() < rows * nm || v0.len() < rows || v_u.len() < rows * m {
        return Err(CondenseError::Dimension);
    }
    let mut r = 0;
    for k in 0..horizon {
        for i in 0..m {
            for (upper, b) in [(true, du_max[i]), (false, du_min[i])] {
                if !bounded(b) {
                    continue;
                }
                let sign = if upper { T::one() } else { -T::one() };
                let wr = &mut w[r * nm..(r + 1) * nm];
                for v in wr.iter_mut() {
                    *v = T::zero();
                }
                wr[k * m + i] = sign;
                let vu = &mut v_u[r * m..(r + 1) * m];
                for v in vu.iter_mut() {
                    *v = T::zero();
                }
                if k == 0 {
                    vu[i] = sign;
                } else {
                    wr[(k - 1) * m + i] = -sign;
                }
                v0[r] = sign * b;
                r += 1;
            }
        }
    }
    Ok(r)
}

/// The unconstrained optimum's map of (2.116): `k = −H⁻¹ f` for the `c` columns of `f` (nz × c,
/// row-major), through the inverse factor `linv` = L⁻¹ of H = LLᵀ
/// ([`crate::qp::dense::inverse_factor`]): first t = L⁻¹ f, then k = −L⁻ᵀ t. `scratch` holds t
/// (nz·c). With `w` (m_in × nz) given, `wk` = W k as well (the rows' slack map at the
/// unconstrained optimum). The one implementation used by the compiler (K_p, k0 of
/// `#[linear_mpc]` and the normal-form MPC) and by parametric controllers at run time.
#[allow(clippy::too_many_arguments)]
pub fn unconstrained_map<T: Real>(
    linv: &[T],
    f: &[T],
    nz: usize,
    c: usize,
    w: Option<(&[T], usize, &mut [T])>,
    k: &mut [T],
    scratch: &mut [T],
) -> Result<(), CondenseError> {
    if linv.len() < nz * nz || f.len() < nz * c || k.len() < nz * c || scratch.len() < nz * c {
        return Err(CondenseError::Dimension);
    }
    let t = &mut scratch[..nz * c];
    for i in 0..nz {
        for j in 0..c {
            let mut s = T::zero();
            for l in 0..=i {
                s += linv[i * nz + l] * f[l * c + j];
            }
            t[i * c + j] = s;
        }
    }
    for i in 0..nz {
        for j in 0..c {
            let mut s = T::zero();
            for l in i..nz {
                s += linv[l * nz + i] * t[l * c + j];
            }
            k[i * c + j] = -s;
        }
    }
    if let Some((w, m_in, wk)) = w {
        if w.len() < m_in * nz || wk.len() < m_in * c {
            return Err(CondenseError::Dimension);
        }
        crate::linalg::matmul(
            &w[..m_in * nz],
            &k[..nz * c],
            m_in,
            nz,
            c,
            &mut wk[..m_in * c],
        );
        if !finite(&wk[..m_in * c]) {
            return Err(CondenseError::NonFinite);
        }
    }
    if !finite(&k[..nz * c]) {
        return Err(CondenseError::NonFinite);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_of_a_scalar_system() {
        // x+ = 2x + u, N = 2: x1 = 2x0 + u0, x2 = 4x0 + 2u0 + u1.
        let (mut sx, mut su) = ([0.0; 2], [0.0; 4]);
        prediction(&[2.0], &[1.0], 1, 1, 2, &mut sx, &mut su).unwrap();
        assert_eq!(sx, [2.0, 4.0]);
        assert_eq!(su, [1.0, 0.0, 2.0, 1.0]);
        // x(k) ≤ 3 for k = 1, 2 and no lower bound.
        let (mut w, mut v0, mut vx) = ([0.0; 4], [0.0; 2], [0.0; 2]);
        let rows = bound_rows(
            &sx,
            &su,
            &[1.0],
            None,
            &[-1e30],
            &[3.0],
            1,
            1,
            1,
            2,
            1,
            2,
            &mut w,
            &mut v0,
            &mut vx,
        )
        .unwrap();
        assert_eq!(rows, 2);
        assert_eq!(w, [1.0, 0.0, 2.0, 1.0]);
        assert_eq!(v0, [3.0, 3.0]);
        assert_eq!(vx, [-2.0, -4.0]);
        // Rate rows: |u(k) − u(k−1)| ≤ 0.5.
        let (mut w, mut v0, mut vu) = ([0.0; 8], [0.0; 4], [0.0; 4]);
        let rows = rate_rows(&[-0.5], &[0.5], 1, 2, &mut w, &mut v0, &mut vu).unwrap();
        assert_eq!(rows, 4);
        assert_eq!(w, [1.0, 0.0, -1.0, 0.0, -1.0, 1.0, 1.0, -1.0]);
        assert_eq!(vu, [1.0, -1.0, 0.0, 0.0]);
        assert_eq!(v0, [0.5, 0.5, 0.5, 0.5]);
    }

    #[test]
    fn unconstrained_map_solves_through_the_inverse_factor() {
        // H = [2 1; 1 2], f = [1; 0]: k = −H⁻¹f = [−2/3; 1/3], W = [1 1]: W k = −1/3.
        let h = [2.0, 1.0, 1.0, 2.0];
        let mut linv = [0.0; 4];
        crate::qp::dense::inverse_factor(&h, 2, &mut linv).unwrap();
        let (mut k, mut wk, mut t) = ([0.0_f64; 2], [0.0_f64; 1], [0.0_f64; 2]);
        let w = Some((&[1.0, 1.0][..], 1, &mut wk[..]));
        unconstrained_map(&linv, &[1.0, 0.0], 2, 1, w, &mut k, &mut t).unwrap();
        assert!((k[0] + 2.0 / 3.0).abs() < 1e-15 && (k[1] - 1.0 / 3.0).abs() < 1e-15);
        assert!((wk[0] + 1.0 / 3.0).abs() < 1e-15);
        let short = unconstrained_map(&linv, &[1.0], 2, 1, None, &mut k, &mut t);
        assert_eq!(short, Err(CondenseError::Dimension));
        let inf = unconstrained_map(&linv, &[f64::INFINITY, 0.0], 2, 1, None, &mut k, &mut t);
        assert_eq!(inf, Err(CondenseError::NonFinite));
    }

    #[test]
    fn zero_horizon_and_overflow_are_errors() {
        let (mut sx, mut su) = ([0.0; 2], [0.0; 4]);
        assert_eq!(
            prediction(&[2.0], &[1.0], 1, 1, 0, &mut sx, &mut su),
            Err(CondenseError::Dimension)
        );
        let (mut sx, mut su) = ([0.0; 3], [0.0; 9]);
        assert_eq!(
            prediction(&[1e200], &[1.0], 1, 1, 3, &mut sx, &mut su),
            Err(CondenseError::NonFinite)
        );
    }
}
