//! The steady-state Kalman filter of `#[linear_mpc(observer = kalman, …)]`: the state (and,
//! with offset-free tracking, the input disturbance) estimated from the measured outputs.
//!
//! The model of the filter is, with ξ the estimated state (ξ = x, or ξ = [x; d] with
//! offset-free tracking, d the constant input disturbance of x(k+1) = Ax + B(u + d)),
//!
//! ```text
//! ξ(k+1) = A_e ξ(k) + B_e u(k) + w(k),   y(k) = C_e ξ(k) + v(k),   w ~ (0, W_e), v ~ (0, V)
//! A_e = A, B_e = B, C_e = C              (without offset-free tracking)
//! A_e = [[A, B], [0, I]], B_e = [B; 0], C_e = [C, 0],  W_e = diag(W, W_d)   (with it)
//! ```
//!
//! and its gain is computed at compile time from the filter's discrete Riccati equation (the
//! dual of the LQR one, solved by [`crate::riccati::dare`] with (A_eᵀ, C_eᵀ, W_e, V)):
//!
//! ```text
//! P = A_e P A_eᵀ − A_e P C_eᵀ (C_e P C_eᵀ + V)⁻¹ C_e P A_eᵀ + W_e     (a priori covariance)
//! M = P C_eᵀ (C_e P C_eᵀ + V)⁻¹                                       (current-form gain)
//! ```
//!
//! At run time, in current (filter) form, each sample:
//!
//! ```text
//! correct:  ξ̂(k|k)   = ξ̂(k|k−1) + M (y(k) − C_e ξ̂(k|k−1))     ([`correct`])
//! predict:  ξ̂(k+1|k) = A_e ξ̂(k|k) + B_e u(k)                    ([`predict`])
//! ```
//!
//! which is the predictor form ξ̂(k+1|k) = A_e ξ̂(k|k−1) + B_e u + L (y − C_e ξ̂(k|k−1)) with
//! L = A_e M; the error ξ − ξ̂(k|k−1) evolves by A_e − L C_e, stable by construction. No heap:
//! the caller owns every vector.

use super::MpcError;
use crate::Real;
use crate::linalg::dot;

/// The filter's fixed data (row-major tables emitted by `#[linear_mpc]`).
#[derive(Debug, Clone, Copy)]
pub struct KalmanData<'a, T> {
    /// Estimated states n_e (n, or n + m with offset-free tracking).
    pub ne: usize,
    /// Inputs m.
    pub nu: usize,
    /// Measured outputs n_y.
    pub ny: usize,
    /// A_e (n_e×n_e).
    pub a: &'a [T],
    /// B_e (n_e×m).
    pub b: &'a [T],
    /// C_e (n_y×n_e).
    pub c: &'a [T],
    /// The current-form gain M (n_e×n_y).
    pub m: &'a [T],
}

/// The filter's data for each float type of a generated controller.
pub trait KalmanTables<T: 'static> {
    /// The data, in `'static` tables computed by the compiler.
    const KALMAN: KalmanData<'static, T>;
}

/// The measurement update ξ̂(k|k) = ξ̂(k|k−1) + M (y − C_e ξ̂(k|k−1)) into `post` (n_e);
/// `innov` (n_y) receives the innovation y − C_e ξ̂(k|k−1). A non-finite `y` entry is
/// [`MpcError::NonFiniteOutput`] and a non-finite result [`MpcError::NonFiniteState`] (its
/// index), both before `post` is written: the caller's estimate never turns NaN.
pub fn correct<T: Real>(
    data: &KalmanData<'_, T>,
    prior: &[T],
    y: &[T],
    post: &mut [T],
    innov: &mut [T],
) -> Result<(), MpcError> {
    let (ne, ny) = (data.ne, data.ny);
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(MpcError::NonFiniteOutput(i));
    }
    for (i, e) in innov.iter_mut().enumerate().take(ny) {
        *e = y[i] - dot(&data.c[i * ne..(i + 1) * ne], &prior[..ne]);
    }
    let innov = &innov[..ny];
    let next = |i: usize| prior[i] + dot(&data.m[i * ny..(i + 1) * ny], innov);
    if let Some(i) = (0..ne).find(|&i| !next(i).is_finite()) {
        return Err(MpcError::NonFiniteState(i));
    }
    for (i, p) in post.iter_mut().enumerate().take(ne) {
        *p = next(i);
    }
    Ok(())
}

/// The time update ξ̂(k+1|k) = A_e ξ̂(k|k) + B_e u(k) into `prior` (n_e). A non-finite `u`
/// entry is [`MpcError::NonFiniteInput`], a non-finite result [`MpcError::NonFiniteState`],
/// both before `prior` is written.
pub fn predict<T: Real>(
    data: &KalmanData<'_, T>,
    post: &[T],
    u: &[T],
    prior: &mut [T],
) -> Result<(), MpcError> {
    let (ne, m) = (data.ne, data.nu);
    if let Some(j) = u.iter().position(|v| !v.is_finite()) {
        return Err(MpcError::NonFiniteInput(j));
    }
    let next = |i: usize| {
        dot(&data.a[i * ne..(i + 1) * ne], &post[..ne]) + dot(&data.b[i * m..(i + 1) * m], &u[..m])
    };
    if let Some(i) = (0..ne).find(|&i| !next(i).is_finite()) {
        return Err(MpcError::NonFiniteState(i));
    }
    for (i, p) in prior.iter_mut().enumerate().take(ne) {
        *p = next(i);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scalar random walk x(k+1) = x + u + w, y = x + v: M = P/(P + V) with P the positive root
    /// of P² − W P − W V = 0 (a priori: P = P_post + W, P_post = PV/(P + V)).
    #[test]
    fn scalar_filter() {
        let (w, v) = (0.1f64, 0.5);
        let p = (w + (w * w + 4.0 * w * v).sqrt()) / 2.0;
        let m = [p / (p + v)];
        let data = KalmanData {
            ne: 1,
            nu: 1,
            ny: 1,
            a: &[1.0],
            b: &[1.0],
            c: &[1.0],
            m: &m,
        };
        let (mut post, mut innov, mut prior) = ([0.0], [0.0], [0.0]);
        correct(&data, &[0.0], &[1.0], &mut post, &mut innov).unwrap();
        assert!((post[0] - m[0]).abs() < 1e-15);
        predict(&data, &post, &[0.5], &mut prior).unwrap();
        assert!((prior[0] - m[0] - 0.5).abs() < 1e-15);
        assert_eq!(
            correct(&data, &prior, &[f64::NAN], &mut post, &mut innov),
            Err(MpcError::NonFiniteOutput(0))
        );
        assert_eq!(
            predict(&data, &post, &[f64::INFINITY], &mut prior),
            Err(MpcError::NonFiniteInput(0))
        );
        assert!(
            (prior[0] - m[0] - 0.5).abs() < 1e-15,
            "unchanged after an error"
        );
    }
}
