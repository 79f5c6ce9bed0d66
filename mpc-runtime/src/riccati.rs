//! The discrete algebraic Riccati equation, for the terminal weight `terminal = riccati` and the
//! LQR gain used by prestabilisation and by the disturbance observer, and — on the dual pair
//! (Aᵀ, Cᵀ) with the noise covariances (W, V) as weights — for the steady-state Kalman filter of
//! `observer = kalman` (its P is then the a priori error covariance and K = Lᵀ, the transposed
//! predictor gain; [`crate::controller::kalman`]).
//!
//! ```text
//! P = AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q,        K = (R + BᵀPB)⁻¹ BᵀPA
//! ```
//!
//! P is the cost-to-go of the infinite-horizon LQR problem (2.111) with N → ∞, so using it as
//! terminal weight makes the finite-horizon cost equal the infinite-horizon one while no
//! constraint is active. Solved by the structure-preserving doubling algorithm (Chu, Fan & Lin
//! 2005), which converges quadratically:
//!
//! ```text
//! A₀ = A, G₀ = B R⁻¹ Bᵀ, H₀ = Q
//! W = I + G_k H_k
//! A_{k+1} = A_k W⁻¹ A_k,   G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ,   H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k
//! ```
//!
//! with H_k → P. The answer is checked by its residual, so a non-stabilisable pair is an error,
//! never a wrong P.

use crate::Real;
use crate::linalg::{matmul, solve_in_place};

/// Length of the workspace [`dare`] needs for `n` states and `m` inputs.
pub const fn dare_work_len(n: usize, m: usize) -> usize {
    9 * n * n + 2 * m * m + 3 * n * m
}

/// Why the Riccati equation could not be solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiccatiError {
    /// A slice is shorter than the dimensions say.
    Dimension,
    /// The data is not finite.
    NonFinite,
    /// R (or R + BᵀPB) is singular.
    Singular,
    /// The iteration did not converge, or its answer does not satisfy the equation: (A, B) is not
    /// stabilisable or (A, Q) not detectable.
    NoConvergence,
}

impl core::fmt::Display for RiccatiError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            RiccatiError::Dimension => "slice shorter than its dimensions",
            RiccatiError::NonFinite => "data is not finite",
            RiccatiError::Singular => "R + BᵀPB is singular",
            RiccatiError::NoConvergence => {
                "the Riccati iteration did not converge: (A, B) not stabilisable or (A, Q) not detectable"
            }
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for RiccatiError {}

fn transpose<T: Real>(a: &[T], r: usize, c: usize, out: &mut [T]) {
    for i in 0..r {
        for j in 0..c {
            out[j * r + i] = a[i * c + j];
        }
    }
}

fn symmetrize<T: Real>(a: &mut [T], n: usize) {
    let half = T::lit(0.5);
    for i in 0..n {
        for j in 0..i {
            let v = (a[i * n + j] + a[j * n + i]) * half;
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
}

/// Solves the discrete algebraic Riccati equation for P (n×n) and the gain K (m×n).
///
/// `a` n×n, `b` n×m, `q` n×n (symmetric positive semidefinite), `r` m×m (symmetric positive
/// definite), all row-major. `work` has [`dare_work_len`] elements.
#[allow(clippy::too_many_arguments)]
pub fn dare<T: Real>(
    a: &[T],
    b: &[T],
    q: &[T],
    r: &[T],
    n: usize,
    m: usize,
    p: &mut [T],
    k: &mut [T],
    work: &mut [T],
) -> Result<(), RiccatiError> {
    let (nn, mm, nm) = (n * n, m * m, n * m);
    if a.len() < nn
        || b.len() < nm
        || q.len() < nn
        || r.len() < mm
        || p.len() < nn
        || k.len() < nm
        || work.len() < dare_work_len(n, m)
    {
        return Err(RiccatiError::Dimension);
    }
    if a[..nn]
        .iter()
        .chain(&b[..nm])
        .chain(&q[..nn])
        .chain(&r[..mm])
        .any(|v| !v.is_finite())
    {
        return Err(RiccatiError::NonFinite);
    }
    let (ak, rest) = work.split_at_mut(nn);
    let (gk, rest) = rest.split_at_mut(nn);
    let (hk, rest) = rest.split_at_mut(nn);
    let (wm, rest) = rest.split_at_mut(nn);
    let (x1, rest) = rest.split_at_mut(nn);
    let (x2, rest) = rest.split_at_mut(nn);
    let (t1, rest) = rest.split_at_mut(nn);
    let (t2, rest) = rest.split_at_mut(nn);
    let (at, rest) = rest.split_at_mut(nn);
    let (rinv_bt, rest) = rest.split_at_mut(nm);
    let (rc, rest) = rest.split_at_mut(mm);
    let (bt, rest) = rest.split_at_mut(nm);
    let (s_mm, rest) = rest.split_at_mut(mm);
    let (pb, _) = rest.split_at_mut(nm);

    // G₀ = B R⁻¹ Bᵀ.
    transpose(b, n, m, bt);
    rinv_bt.copy_from_slice(&bt[..nm]);
    rc.copy_from_slice(&r[..mm]);
    solve_in_place(rc, m, rinv_bt, n).map_err(|_| RiccatiError::Singular)?;
    matmul(b, rinv_bt, n, m, n, gk);
    symmetrize(gk, n);
    ak.copy_from_slice(&a[..nn]);
    hk.copy_from_slice(&q[..nn]);
    symmetrize(hk, n);

    let tol = T::epsilon() * T::lit(64.0);
    let mut converged = false;
    for _ in 0..100 {
        // W = I + G H.
        matmul(gk, hk, n, n, n, wm);
        for i in 0..n {
            wm[i * n + i] += T::one();
        }
        // x1 = W⁻¹ A, x2 = W⁻¹ G (both solved with the same W; it is destroyed, so twice).
        x1.copy_from_slice(ak);
        t1.copy_from_slice(wm);
        solve_in_place(t1, n, x1, n).map_err(|_| RiccatiError::NoConvergence)?;
        x2.copy_from_slice(gk);
        solve_in_place(wm, n, x2, n).map_err(|_| RiccatiError::NoConvergence)?;
        transpose(ak, n, n, at);
        // H += Aᵀ H W⁻¹A.
        matmul(hk, x1, n, n, n, t1);
        matmul(at, t1, n, n, n, t2);
        let mut dnorm = T::zero();
        let mut hnorm = T::zero();
        for i in 0..nn {
            hk[i] += t2[i];
            dnorm = dnorm.max(t2[i].abs());
            hnorm = hnorm.max(hk[i].abs());
        }
        symmetrize(hk, n);
        // G += A W⁻¹G Aᵀ.
        matmul(x2, at, n, n, n, t1);
        matmul(ak, t1, n, n, n, t2);
        for i in 0..nn {
            gk[i] += t2[i];
        }
        symmetrize(gk, n);
        // A ← A W⁻¹ A.
        matmul(ak, x1, n, n, n, t1);
        ak.copy_from_slice(t1);
        if hk
            .iter()
            .chain(gk.iter())
            .chain(ak.iter())
            .any(|v| !v.is_finite())
        {
            return Err(RiccatiError::NoConvergence);
        }
        if dnorm <= tol * hnorm.max(T::one()) {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(RiccatiError::NoConvergence);
    }
    p[..nn].copy_from_slice(hk);
    // K = (R + BᵀPB)⁻¹ BᵀPA.
    matmul(p, b, n, n, m, pb); // P B (n×m)
    matmul(bt, pb, m, n, m, s_mm); // BᵀPB
    for i in 0..mm {
        s_mm[i] += r[i];
    }
    rc.copy_from_slice(s_mm);
    // BᵀPA = (PB)ᵀ A  (m×n) into k, then solve.
    transpose(pb, n, m, bt);
    matmul(bt, a, m, n, n, k);
    solve_in_place(rc, m, k, n).map_err(|_| RiccatiError::Singular)?;
    // Residual check: ‖AᵀPA − AᵀPB K + Q − P‖ small relative to ‖P‖.
    transpose(a, n, n, at);
    matmul(p, a, n, n, n, t1); // PA
    matmul(at, t1, n, n, n, t2); // AᵀPA
    // AᵀPB K = Aᵀ (PB K)
    matmul(pb, k, n, m, n, t1); // PBK
    matmul(at, t1, n, n, n, x1); // AᵀPBK
    let mut res = T::zero();
    let mut pn = T::zero();
    for i in 0..nn {
        let v = t2[i] - x1[i] + q[i] - p[i];
        res = res.max(v.abs());
        pn = pn.max(p[i].abs());
    }
    let limit = T::lit(1e-8).max(T::epsilon().sqrt()) * pn.max(T::one());
    if res.is_nan() || res > limit {
        return Err(RiccatiError::NoConvergence);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_riccati_matches_closed_form() {
        // p = a²p − a²b²p²/(r + b²p) + q  ⇒  b²p² + (r − a²r − qb²)p − qr = 0.
        let (a, b, q, r) = (1.2f64, 0.5, 1.0, 0.1);
        let (mut p, mut k) = ([0.0], [0.0]);
        let mut w = [0.0; dare_work_len(1, 1)];
        dare(&[a], &[b], &[q], &[r], 1, 1, &mut p, &mut k, &mut w).unwrap();
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let want = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        assert!((p[0] - want).abs() < 1e-12 * want, "{} {}", p[0], want);
        assert!((k[0] - b * p[0] * a / (r + b * b * p[0])).abs() < 1e-12);
    }

    #[test]
    fn double_integrator_satisfies_the_equation() {
        let a: [f64; 4] = [1.0, 0.1, 0.0, 1.0];
        let b: [f64; 2] = [0.005, 0.1];
        let q = [1.0, 0.0, 0.0, 0.5];
        let r = [0.1];
        let (mut p, mut k) = ([0.0; 4], [0.0; 2]);
        let mut w = [0.0; dare_work_len(2, 1)];
        dare(&a, &b, &q, &r, 2, 1, &mut p, &mut k, &mut w).unwrap();
        // A − BK is stable (spectral radius < 1): check via trace and determinant.
        let acl = [
            a[0] - b[0] * k[0],
            a[1] - b[0] * k[1],
            a[2] - b[1] * k[0],
            a[3] - b[1] * k[1],
        ];
        let det = acl[0] * acl[3] - acl[1] * acl[2];
        let tr = acl[0] + acl[3];
        assert!(det.abs() < 1.0 && tr.abs() < 1.0 + det, "{acl:?}");
        assert!((p[1] - p[2]).abs() < 1e-14);
    }

    #[test]
    fn unstabilisable_is_an_error() {
        // Unstable mode a = 2 not reachable (b = 0).
        let (mut p, mut k) = ([0.0], [0.0]);
        let mut w = [0.0; dare_work_len(1, 1)];
        assert!(dare(&[2.0], &[0.0], &[1.0], &[1.0], 1, 1, &mut p, &mut k, &mut w).is_err());
        assert_eq!(
            dare(
                &[f64::NAN],
                &[0.0],
                &[1.0],
                &[1.0],
                1,
                1,
                &mut p,
                &mut k,
                &mut w
            ),
            Err(RiccatiError::NonFinite)
        );
    }
}
