//! The steady-state Kalman filter of `#[linear_mpc(observer = kalman, …)]`, designed at compile
//! time: the state x (and, with `offset_free = true`, the constant input disturbance d of the
//! offset-free model x(k+1) = Ax + B(u + d)) estimated from the measured outputs y = Cx.
//!
//! ```text
//! ξ = x:       A_e = A,               B_e = B,      C_e = C,       W_e = W
//! ξ = [x; d]:  A_e = [[A, B], [0, I]], B_e = [B; 0], C_e = [C, 0], W_e = diag(W, W_d)
//!
//! P = A_e P A_eᵀ − A_e P C_eᵀ (C_e P C_eᵀ + V)⁻¹ C_e P A_eᵀ + W_e   (filter DARE, a priori P)
//! M = P C_eᵀ (C_e P C_eᵀ + V)⁻¹,   L = A_e M                          (current, predictor gain)
//! ```
//!
//! P is the DARE of the dual pair (A_eᵀ, C_eᵀ) with weights (W_e, V), solved by the same
//! [`mpc_runtime::riccati::dare`] as the LQR's terminal weight (its K is then Lᵀ). Refused,
//! each on the user's tokens: no `c`, covariances of the wrong size, W not symmetric positive
//! semidefinite, V (and W_d) not symmetric positive definite, (C_e, A_e) not detectable (a mode
//! |λ| ≥ 1 no output sees, named), and a Riccati equation without a stabilising solution.

use super::modes;
use crate::parse::attr::Matrix;
use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::{KalmanDecl, MpcDecl, Spanned};
use mpc_runtime::riccati;
use nalgebra::{Complex, DMatrix};

/// The filter as the emitter writes it out (row-major).
#[derive(Clone, Debug, Default)]
pub struct KalmanSynth {
    /// Estimated states n_e: n, or n + m with offset-free tracking.
    pub ne: usize,
    /// Measured outputs n_y.
    pub ny: usize,
    /// The filter estimates the input disturbance too (ξ = [x; d]).
    pub offset_free: bool,
    /// A_e (n_e×n_e).
    pub a_e: Vec<f64>,
    /// B_e (n_e×m).
    pub b_e: Vec<f64>,
    /// C_e (n_y×n_e).
    pub c_e: Vec<f64>,
    /// W_e (n_e×n_e).
    pub w_e: Vec<f64>,
    /// V (n_y×n_y).
    pub v: Vec<f64>,
    /// The a priori steady-state error covariance P (n_e×n_e).
    pub p: Vec<f64>,
    /// The current-form gain M (n_e×n_y).
    pub m: Vec<f64>,
    /// The predictor-form gain L = A_e M (n_e×n_y).
    pub l: Vec<f64>,
    /// Spectral radius of the error dynamics A_e − L C_e (< 1).
    pub rho: f64,
}

fn rows_of(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

/// A covariance: `k`×`k`, symmetric, and positive definite (`definite`) or semidefinite; the
/// error names the key and what it is for.
fn check_cov(
    cx: &Ctxt,
    s: &Spanned<Matrix>,
    k: usize,
    (key, per): (&str, &str),
    definite: bool,
) -> Option<DMatrix<f64>> {
    let m = DMatrix::from_row_slice(s.value.rows, s.value.cols, &s.value.data);
    if m.nrows() != k || m.ncols() != k {
        cx.error_spanned_by(
            &s.expr,
            format!(
                "`{key}` must be {k}×{k} (one row and column per {per}), or a list of {k} variances \
                 (its diagonal), but it is {}×{}",
                m.nrows(),
                m.ncols()
            ),
        );
        return None;
    }
    let scale = m.amax().max(1e-300);
    if m.iter().any(|v| !v.is_finite()) || (&m - m.transpose()).amax() > 1e-12 * scale {
        cx.error_spanned_by(
            &s.expr,
            format!("`{key}` must be a finite symmetric matrix"),
        );
        return None;
    }
    let e = m.clone().symmetric_eigen().eigenvalues;
    let lo = e.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = e.iter().cloned().fold(0.0, f64::max);
    let bad = if definite {
        lo <= 1e-12 * hi || lo <= 0.0
    } else {
        lo < -1e-12 * hi.max(1.0)
    };
    if bad {
        let (kind, why) = if definite {
            (
                "positive definite",
                "every measured output needs some noise: V ≻ 0 keeps C P Cᵀ + V invertible",
            )
        } else {
            (
                "positive semidefinite",
                "a covariance has no negative variance",
            )
        };
        cx.error_spanned_by(
            &s.expr,
            format!(
                "`{key}` must be symmetric {kind} ({why}), but its smallest eigenvalue is {lo:.3e}"
            ),
        );
        return None;
    }
    Some(m)
}

/// The covariances checked against the sizes: (W_e, V), W_e = diag(W, W_d) with offset-free
/// tracking. Every error is reported.
fn covariances(
    cx: &Ctxt,
    decl: &MpcDecl,
    k: &KalmanDecl,
    (n, m, ny): (usize, usize, usize),
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let w = check_cov(cx, &k.process, n, ("process_noise", "state"), false);
    let v = check_cov(
        cx,
        &k.measurement,
        ny,
        ("measurement_noise", "measured output (row of `c`)"),
        true,
    );
    let wd = match (&k.disturbance, decl.offset_free.is_some()) {
        (Some(d), true) => check_cov(cx, d, m, ("disturbance_noise", "input"), true).map(Some),
        (None, true) => {
            cx.error_spanned_by(
                &k.at,
                format!(
                    "with `offset_free = true` the Kalman filter also estimates the input disturbance d: give \
                     `disturbance_noise = […]` (one variance > 0 per input, {m} in all), the covariance W_d of its random walk \
                     d(k+1) = d(k) + w_d (larger: faster, noisier disturbance estimate)"
                ),
            );
            None
        }
        (Some(d), false) => {
            cx.error_spanned_by(
                &d.expr,
                "`disturbance_noise` is the covariance of the input-disturbance model of `offset_free = true`, \
                 which is not enabled: add `offset_free = true` (with `y_ref`) or remove `disturbance_noise`",
            );
            None
        }
        (None, false) => Some(None),
    };
    let (w, v, wd) = (w?, v?, wd?);
    let ne = n + if wd.is_some() { m } else { 0 };
    let mut we = DMatrix::<f64>::zeros(ne, ne);
    we.view_mut((0, 0), (n, n)).copy_from(&w);
    if let Some(wd) = wd {
        we.view_mut((n, n), (m, m)).copy_from(&wd);
    }
    Some((we, v))
}

/// The filter's model (A_e, B_e, C_e): the plant, or the offset-free disturbance model.
fn model(
    (a, b, c): (&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>),
    offset_free: bool,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (n, m, ny) = (a.nrows(), b.ncols(), c.nrows());
    if !offset_free {
        return (a.clone(), b.clone(), c.clone());
    }
    let ne = n + m;
    let mut ae = DMatrix::<f64>::identity(ne, ne);
    ae.view_mut((0, 0), (n, n)).copy_from(a);
    ae.view_mut((0, n), (n, m)).copy_from(b);
    let mut be = DMatrix::<f64>::zeros(ne, m);
    be.view_mut((0, 0), (n, m)).copy_from(b);
    let mut ce = DMatrix::<f64>::zeros(ny, ne);
    ce.view_mut((0, 0), (ny, n)).copy_from(c);
    (ae, be, ce)
}

fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.clone()
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Refuses a (C_e, A_e) that is not detectable, naming every unseen mode; on `c`.
fn check_detectable(
    cx: &Ctxt,
    c_expr: &syn::Expr,
    (ae, ce): (&DMatrix<f64>, &DMatrix<f64>),
    offset_free: bool,
) -> Option<()> {
    let modes = modes::undetected_modes(ae, ce);
    for mode in &modes {
        let v: Vec<String> = mode.vector.iter().map(|z| modes::show(*z)).collect();
        let (model, vec) = if offset_free {
            (
                "the offset-free model [[A, B], [0, I]] of (x, d)",
                " (over x, then d)",
            )
        } else {
            ("A", "")
        };
        cx.error_spanned_by(
            c_expr,
            format!(
                "the Kalman filter needs (C, A) detectable, but {model} has the mode λ = {} (|λ| = {}) with \
                 eigenvector v = [{}]{vec} and C·v = 0: no measured output sees it, so its estimation error \
                 would never decay; measure it (a row of `c` with C·v ≠ 0){}",
                modes::show(mode.eigenvalue),
                modes::show(Complex::new(mode.eigenvalue.norm(), 0.0)),
                v.join(", "),
                if offset_free {
                    " — with `offset_free`, the outputs must also tell the disturbance from the state: \
                     [[I − A, −B], [C, 0]] must be invertible"
                } else {
                    ""
                }
            ),
        );
    }
    modes.is_empty().then_some(())
}

/// Designs the filter of `k` for the discrete model (A, B) and the output matrix C (`None`: not
/// declared, refused). Errors go to `cx`; `None` after one.
pub fn synthesize(
    cx: &Ctxt,
    decl: &MpcDecl,
    k: &KalmanDecl,
    (a, b): (&DMatrix<f64>, &DMatrix<f64>),
    c: Option<&DMatrix<f64>>,
) -> Option<KalmanSynth> {
    let (Some(c), Some(c_decl)) = (c, decl.c.as_ref()) else {
        cx.error_spanned_by(
            &k.at,
            "the Kalman filter estimates the state from the measured outputs y = Cx: give the measurement \
             matrix `c = [[…]]` (one row per measured output, one column per state)",
        );
        return None;
    };
    let (n, m, ny) = (a.nrows(), b.ncols(), c.nrows());
    let (we, v) = covariances(cx, decl, k, (n, m, ny))?;
    let offset_free = decl.offset_free.is_some();
    let (ae, be, ce) = model((a, b, c), offset_free);
    check_detectable(cx, &c_decl.expr, (&ae, &ce), offset_free)?;
    let ne = ae.nrows();
    let (mut p, mut kd) = (vec![0.0; ne * ne], vec![0.0; ny * ne]);
    let mut work = vec![0.0; riccati::dare_work_len(ne, ny)];
    let (aet, cet) = (rows_of(&ae.transpose()), rows_of(&ce.transpose()));
    let (wv, vv) = (rows_of(&we), rows_of(&v));
    let unexcited = |why: String| {
        cx.error_spanned_by(
            &k.process.expr,
            format!(
                "the Kalman filter's Riccati equation has no stabilising solution ({why}): with (C, A) detectable \
                 this means a mode of A on the unit circle (|λ| = 1, e.g. an integrator) that the process noise \
                 does not excite; give that state some process noise in `process_noise`"
            ),
        );
    };
    if let Err(e) = riccati::dare(&aet, &cet, &wv, &vv, ne, ny, &mut p, &mut kd, &mut work) {
        unexcited(e.to_string());
        return None;
    }
    let pm = DMatrix::from_row_slice(ne, ne, &p);
    let pm = (&pm + pm.transpose()) * 0.5;
    let s = &ce * &pm * ce.transpose() + &v;
    let Some(s_inv) = s.cholesky().map(|ch| ch.inverse()) else {
        cx.error_spanned_by(
            &k.measurement.expr,
            "the innovation covariance C P Cᵀ + V is not positive definite (compiler bug: V ≻ 0 was checked)",
        );
        return None;
    };
    let gain = &pm * ce.transpose() * s_inv;
    let l = &ae * &gain;
    let rho = spectral_radius(&(&ae - &l * &ce));
    if rho.is_nan() || rho >= 1.0 {
        unexcited(format!(
            "its solution leaves the error dynamics A − LC with spectral radius {rho:.6}"
        ));
        return None;
    }
    Some(KalmanSynth {
        ne,
        ny,
        offset_free,
        a_e: rows_of(&ae),
        b_e: rows_of(&be),
        c_e: rows_of(&ce),
        w_e: wv,
        v: vv,
        p: rows_of(&pm),
        m: rows_of(&gain),
        l: rows_of(&l),
        rho,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::attr::Args;
    use quote::quote;

    fn design(ts: proc_macro2::TokenStream) -> Result<KalmanSynth, Vec<String>> {
        let args = Args::parse(ts).map_err(|e| vec![e.to_string()])?;
        let cx = Ctxt::new();
        let decl = crate::parse::mpc::parse(&args, &cx, proc_macro2::Span::call_site(), false);
        let out = decl.and_then(|d| {
            let crate::parse::mpc::DeclModel::Discrete { a, b } = &d.model else {
                return None;
            };
            let am = DMatrix::from_row_slice(a.value.rows, a.value.cols, &a.value.data);
            let bm = DMatrix::from_row_slice(b.value.rows, b.value.cols, &b.value.data);
            let c =
                d.c.as_ref()
                    .map(|c| DMatrix::from_row_slice(c.value.rows, c.value.cols, &c.value.data));
            synthesize(&cx, &d, d.kalman.as_ref()?, (&am, &bm), c.as_ref())
        });
        match cx.check() {
            Ok(()) => Ok(out.expect("no error, so a filter")),
            Err(e) => Err(e.into_iter().map(|e| e.to_string()).collect()),
        }
    }

    /// Scalar: P = a²P − a²P²/(P + v) + w ⇔ P² + (v − a²v − w)P − wv = 0, M = P/(P + v).
    #[test]
    fn scalar_filter_matches_the_closed_form() {
        let (a, w, v) = (0.9f64, 0.2, 0.5);
        let k = design(quote!(
            a = [[0.9]],
            b = [[1.0]],
            c = [[1.0]],
            q = [[1.0]],
            r = [[1.0]],
            horizon = 3,
            process_noise = [0.2],
            measurement_noise = [0.5]
        ))
        .unwrap();
        let qb = v - a * a * v - w;
        let p = (-qb + (qb * qb + 4.0 * w * v).sqrt()) / 2.0;
        assert!((k.p[0] - p).abs() < 1e-12, "{} {p}", k.p[0]);
        assert!((k.m[0] - p / (p + v)).abs() < 1e-12);
        assert!((k.l[0] - a * p / (p + v)).abs() < 1e-12);
        assert!(k.rho < 1.0 && k.ne == 1 && !k.offset_free);
    }

    /// With `offset_free` the filter's state is (x, d) and its error dynamics are stable.
    #[test]
    fn offset_free_estimates_the_disturbance() {
        let k = design(quote!(
            a = [[1.0, 0.1], [0.0, 1.0]],
            b = [[0.005], [0.1]],
            c = [[1.0, 0.0]],
            q = diag(1.0, 1.0),
            r = [[0.1]],
            horizon = 5,
            y_ref = [0.0],
            offset_free = true,
            process_noise = [1e-6, 1e-4],
            measurement_noise = [1e-4],
            disturbance_noise = [1e-3]
        ))
        .unwrap();
        assert_eq!((k.ne, k.ny), (3, 1));
        assert_eq!(k.a_e, [1.0, 0.1, 0.005, 0.0, 1.0, 0.1, 0.0, 0.0, 1.0]);
        assert!(k.rho < 1.0);
        assert!(k.m[2] > 0.0, "the disturbance's gain {}", k.m[2]);
    }

    #[test]
    fn refusals_name_the_problem() {
        let e = design(quote!(
            a = [[1.0, 0.1], [0.0, 1.0]],
            b = [[0.005], [0.1]],
            q = diag(1.0, 1.0),
            r = [[0.1]],
            horizon = 5,
            observer = kalman,
            process_noise = [1.0, 1.0],
            measurement_noise = [1.0]
        ))
        .unwrap_err();
        assert!(e[0].contains("`c = [[…]]`"), "{e:?}");
        let e = design(quote!(
            a = [[0.5, 0.0], [0.0, 1.0]],
            b = [[1.0], [1.0]],
            c = [[1.0, 0.0]],
            q = diag(1.0, 1.0),
            r = [[0.1]],
            horizon = 5,
            process_noise = [1.0, 1.0],
            measurement_noise = [1.0]
        ))
        .unwrap_err();
        assert!(
            e[0].contains("λ = 1 ") && e[0].contains("v = [0, 1]"),
            "{e:?}"
        );
        let e = design(quote!(
            a = [[1.0, 0.1], [0.0, 1.0]],
            b = [[0.005], [0.1]],
            c = [[1.0, 0.0]],
            q = diag(1.0, 1.0),
            r = [[0.1]],
            horizon = 5,
            process_noise = [1.0, 1.0],
            measurement_noise = [1.0],
            disturbance_noise = [1.0]
        ))
        .unwrap_err();
        assert!(e[0].contains("not enabled"), "{e:?}");
        let e = design(quote!(
            a = [[1.0, 0.1], [0.0, 1.0]],
            b = [[0.005], [0.1]],
            c = [[1.0, 0.0]],
            q = diag(1.0, 1.0),
            r = [[0.1]],
            horizon = 5,
            process_noise = [0.0, 0.0],
            measurement_noise = [1.0]
        ))
        .unwrap_err();
        assert!(e[0].contains("no stabilising solution"), "{e:?}");
        let e = design(quote!(
            a = [[1.0]],
            b = [[1.0]],
            c = [[1.0]],
            q = [[1.0]],
            r = [[1.0]],
            horizon = 3,
            observer = luenberger,
            process_noise = [1.0],
            measurement_noise = [1.0]
        ))
        .unwrap_err();
        assert!(e[0].contains("accepted are `kalman`"), "{e:?}");
    }
}
