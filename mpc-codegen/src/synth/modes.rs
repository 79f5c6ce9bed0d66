//! The modes of the discrete model an MPC cannot or will not act on (issue 15.5).
//!
//! A mode of x(k+1) = Ax(k) + Bu(k) with eigenvalue |λ| > 1 grows as λᵏ. The condensed MPC
//! (2.128)–(2.136) can only pull it back when
//!
//! - the input reaches it: no left eigenvector w (wᴴA = λwᴴ) has wᴴB = 0 — otherwise wᴴx(k) =
//!   λᵏ wᴴx(0) whatever the inputs (the Popov–Belevitch–Hautus test: rank [A − λI, B] = n);
//! - the cost sees it: no right eigenvector v (Av = λv) has Qv = 0 — otherwise x(0) = v costs
//!   nothing with u = 0, the optimum is u = 0 and x(k) = λᵏv grows unnoticed (rank [A − λI; Q] = n).
//!
//! That is, (A, B) stabilisable and (A, Q^½) detectable on the unstable modes. Every
//! terminal (none, a given P, the Riccati P, the equality) is affected: without the conditions
//! each step may well report `Solved` while the state diverges. Marginal modes (|λ| = 1, an
//! integrator the input cannot reach, such as a modelled constant disturbance) stay bounded and
//! are accepted. A refused model names the mode (λ and its eigenvector); `allow_unstable_modes =
//! true` accepts it knowingly.

use crate::parse::ctxt::Ctxt;
use crate::parse::mpc::MpcDecl;
use nalgebra::{Complex, DMatrix};

/// Modes with |λ| above 1 + this are unstable.
const UNSTABLE_MARGIN: f64 = 1e-9;
/// A rank test's smallest singular value (of the scaled matrix) at or below this is zero.
const RANK_TOL: f64 = 1e-7;

/// Why an unstable mode is out of the controller's reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blind {
    /// The input cannot reach it (wᴴB = 0); the vector is the left eigenvector w.
    Unreachable,
    /// The state weight does not see it (Qv = 0); the vector is the right eigenvector v.
    Unweighted,
}

/// An unstable mode the MPC cannot act on.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Its eigenvalue λ of A (|λ| > 1; of a complex pair, the one with Im λ > 0).
    pub eigenvalue: Complex<f64>,
    /// The eigenvector of the test that failed, scaled so its largest entry is 1.
    pub vector: Vec<Complex<f64>>,
    /// Which test failed.
    pub why: Blind,
}

/// The unstable eigenvalues of `a`, each once (a conjugate pair by its Im > 0 member).
fn unstable_eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    eigenvalues_beyond(a, 1.0 + UNSTABLE_MARGIN)
}

/// The eigenvalues of `a` of modulus above `radius`, each once (a conjugate pair by its
/// Im > 0 member).
fn eigenvalues_beyond(a: &DMatrix<f64>, radius: f64) -> Vec<Complex<f64>> {
    let mut out: Vec<Complex<f64>> = Vec::new();
    for l in a.clone().complex_eigenvalues().iter() {
        let near = |z: &Complex<f64>| (z - l).norm() <= 1e-6 * l.norm().max(1.0);
        if l.norm() > radius && l.im >= 0.0 && !out.iter().any(near) {
            out.push(*l);
        }
    }
    out
}

fn complex(m: &DMatrix<f64>, scale: f64) -> DMatrix<Complex<f64>> {
    m.map(|v| Complex::new(v / scale, 0.0))
}

/// Scaled so the entry of largest modulus is 1 (real for a real mode).
fn normalised(v: impl Iterator<Item = Complex<f64>>) -> Vec<Complex<f64>> {
    let v: Vec<Complex<f64>> = v.collect();
    let big = v.iter().copied().fold(Complex::new(0.0, 0.0), |a, z| {
        if z.norm() > a.norm() { z } else { a }
    });
    if big.norm() == 0.0 {
        return v;
    }
    v.iter()
        .map(|z| {
            let w = z / big;
            let clean = |x: f64| if x.abs() < 1e-12 { 0.0 } else { x };
            Complex::new(clean(w.re), clean(w.im))
        })
        .collect()
}

/// The left eigenvector w of λ with wᴴB = 0, if the input cannot reach λ: the left singular
/// vector of the smallest singular value of [(A − λI)/‖A‖, B/‖B‖].
fn unreachable(a: &DMatrix<f64>, b: &DMatrix<f64>, l: Complex<f64>) -> Option<Vec<Complex<f64>>> {
    let n = a.nrows();
    let sa = a.amax().max(l.norm()).max(1e-300);
    let sb = b.amax().max(1e-300);
    let mut m = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
    let shifted = complex(a, sa) - DMatrix::<Complex<f64>>::identity(n, n) * (l / sa);
    m.view_mut((0, 0), (n, n)).copy_from(&shifted);
    m.view_mut((0, n), (n, b.ncols()))
        .copy_from(&complex(b, sb));
    let svd = m.svd(true, false);
    let (i, s) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    let u = svd.u.as_ref()?;
    (*s <= RANK_TOL).then(|| normalised(u.column(i).iter().map(|z| z.conj())))
}

/// The right eigenvector v of λ with Qv = 0, if the state weight does not see λ: the right
/// singular vector of the smallest singular value of [(A − λI)/‖A‖; Q/‖Q‖] (Q any number of
/// rows: also the output matrix C of the detectability test).
fn unweighted(a: &DMatrix<f64>, q: &DMatrix<f64>, l: Complex<f64>) -> Option<Vec<Complex<f64>>> {
    let n = a.nrows();
    let sa = a.amax().max(l.norm()).max(1e-300);
    let sq = q.amax().max(1e-300);
    let mut m = DMatrix::<Complex<f64>>::zeros(n + q.nrows(), n);
    let shifted = complex(a, sa) - DMatrix::<Complex<f64>>::identity(n, n) * (l / sa);
    m.view_mut((0, 0), (n, n)).copy_from(&shifted);
    m.view_mut((n, 0), (q.nrows(), n))
        .copy_from(&complex(q, sq));
    let svd = m.svd(false, true);
    let (i, s) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    let v_t = svd.v_t.as_ref()?;
    (*s <= RANK_TOL).then(|| normalised(v_t.row(i).iter().map(|z| z.conj())))
}

/// Every unstable mode of (A, B) with state weight Q that the input cannot reach or the cost
/// does not see (module docs). Empty for a stabilisable, detectable model.
pub fn blind_modes(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Vec<Mode> {
    let mut out = Vec::new();
    for l in unstable_eigenvalues(a) {
        if let Some(vector) = unreachable(a, b, l) {
            out.push(Mode {
                eigenvalue: l,
                vector,
                why: Blind::Unreachable,
            });
        } else if let Some(vector) = unweighted(a, q, l) {
            out.push(Mode {
                eigenvalue: l,
                vector,
                why: Blind::Unweighted,
            });
        }
    }
    out
}

/// Every mode of A with |λ| ≥ 1 (unstable or marginal) that the measurements y = Cx do not
/// see: an eigenvector v (Av = λv) with Cv = 0 (the PBH test rank [A − λI; C] < n). Empty when
/// (C, A) is detectable, which a state estimator with a stable error needs; the vector is v.
/// Marginal modes count: an unseen integrator's estimate would drift unbounded.
pub fn undetected_modes(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Vec<Mode> {
    eigenvalues_beyond(a, 1.0 - UNSTABLE_MARGIN)
        .into_iter()
        .filter_map(|l| {
            unweighted(a, c, l).map(|vector| Mode {
                eigenvalue: l,
                vector,
                why: Blind::Unweighted,
            })
        })
        .collect()
}

/// A complex number as in the messages: `1.1`, `0.5+0.2i`.
pub fn show(z: Complex<f64>) -> String {
    let r = |x: f64| {
        let s = format!("{x:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    if z.im.abs() < 1e-12 {
        r(z.re)
    } else if z.im > 0.0 {
        format!("{}+{}i", r(z.re), r(z.im))
    } else {
        format!("{}-{}i", r(z.re), r(-z.im))
    }
}

/// The message for one mode.
pub fn describe(mode: &Mode, terminal: &str) -> String {
    let l = mode.eigenvalue;
    let v: Vec<String> = mode.vector.iter().map(|z| show(*z)).collect();
    let v = v.join(", ");
    let what = match mode.why {
        Blind::Unreachable => format!(
            "the input cannot reach it: its left eigenvector w = [{v}] has wᵀB = 0, so wᵀx(k) = λᵏ·wᵀx(0) \
             grows whatever the inputs ((A, B) is not stabilisable)"
        ),
        Blind::Unweighted => format!(
            "the state weight does not see it: its eigenvector v = [{v}] has Qv = 0, so from x(0) = v the optimum is \
             u = 0 and x(k) = λᵏv grows at no cost ((A, Q) is not detectable); weight it in `q`"
        ),
    };
    format!(
        "the discrete model has the unstable mode λ = {} (|λ| = {}), and {what}; every step could report \
         `Solved` while the state diverges ({terminal}); change the model or its inputs, or accept it with \
         `allow_unstable_modes = true`",
        show(l),
        show(Complex::new(l.norm(), 0.0)),
    )
}

/// Refuses a model with an unstable mode the MPC cannot act on ([`blind_modes`]), unless
/// `allow_unstable_modes = true`; the error names each such mode and lands on the model's A.
/// `None` after an error.
pub fn check(
    cx: &Ctxt,
    decl: &MpcDecl,
    at: Option<&dyn quote::ToTokens>,
    (a, b, q): (&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>),
) -> Option<()> {
    if decl.allow_unstable_modes {
        return Some(());
    }
    let modes = blind_modes(a, b, q);
    let terminal = match decl.terminal {
        crate::parse::mpc::Terminal::None => "no terminal ingredient corrects this",
        crate::parse::mpc::Terminal::Equality => {
            "the terminal equality cannot be met from most states"
        }
        _ => "the terminal weight has no stabilising Riccati solution",
    };
    for mode in &modes {
        let msg = describe(mode, terminal);
        match at {
            Some(t) => cx.error_spanned_by(t.to_token_stream(), msg),
            None => cx.error_at(decl.span, msg),
        }
    }
    modes.is_empty().then_some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, v)
    }

    /// The plant: x2 grows by 1.1 per step and B does not reach it.
    #[test]
    fn an_unreachable_unstable_mode_is_named() {
        let a = d(2, 2, &[0.9, 0.0, 0.0, 1.1]);
        let b = d(2, 1, &[1.0, 0.0]);
        let q = DMatrix::identity(2, 2);
        let modes = blind_modes(&a, &b, &q);
        assert_eq!(modes.len(), 1);
        assert_eq!(modes[0].why, Blind::Unreachable);
        assert!((modes[0].eigenvalue - Complex::new(1.1, 0.0)).norm() < 1e-12);
        let v: Vec<f64> = modes[0].vector.iter().map(|z| z.re).collect();
        assert_eq!(v, [0.0, 1.0]);
        let msg = describe(&modes[0], "none");
        assert!(
            msg.contains("λ = 1.1") && msg.contains("w = [0, 1]"),
            "{msg}"
        );
    }

    /// A coupled unreachable mode: A = T diag(0.5, 1.2) T⁻¹, B = T e₁; the left eigenvector of
    /// 1.2 is the second row of T⁻¹.
    #[test]
    fn a_coupled_unreachable_mode_gives_its_left_eigenvector() {
        let t = d(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        let ti = t.clone().try_inverse().unwrap();
        let a = &t * d(2, 2, &[0.5, 0.0, 0.0, 1.2]) * &ti;
        let b = &t * d(2, 1, &[1.0, 0.0]);
        let modes = blind_modes(&a, &b, &DMatrix::identity(2, 2));
        assert_eq!(modes.len(), 1);
        let w: Vec<f64> = modes[0].vector.iter().map(|z| z.re).collect();
        // Row 2 of T⁻¹ is [0, 1]; wᵀB = 0 and wᵀA = 1.2 wᵀ.
        let wv = nalgebra::DVector::from_vec(w.clone());
        assert!((b.transpose() * &wv).amax() < 1e-9, "{w:?}");
        assert!((a.transpose() * &wv - &wv * 1.2).amax() < 1e-9, "{w:?}");
    }

    #[test]
    fn an_unweighted_unstable_mode_is_named() {
        let a = d(2, 2, &[1.2, 0.0, 0.0, 0.5]);
        let b = d(2, 1, &[1.0, 1.0]);
        let q = d(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        let modes = blind_modes(&a, &b, &q);
        assert_eq!(modes.len(), 1);
        assert_eq!(modes[0].why, Blind::Unweighted);
        let v: Vec<f64> = modes[0].vector.iter().map(|z| z.re).collect();
        assert_eq!(v, [1.0, 0.0]);
    }

    /// A complex pair outside the unit circle that B does not reach, beside a reachable state.
    #[test]
    fn an_unreachable_oscillation_is_named_once() {
        let (r, w) = (1.05f64, 0.3f64);
        let a = d(
            3,
            3,
            &[
                0.5,
                0.0,
                0.0,
                0.0,
                r * w.cos(),
                -r * w.sin(),
                0.0,
                r * w.sin(),
                r * w.cos(),
            ],
        );
        let b = d(3, 1, &[1.0, 0.0, 0.0]);
        let modes = blind_modes(&a, &b, &DMatrix::identity(3, 3));
        assert_eq!(modes.len(), 1, "{modes:?}");
        assert!((modes[0].eigenvalue.norm() - r).abs() < 1e-12);
        assert!(modes[0].eigenvalue.im > 0.0);
    }

    /// Stabilisable and detectable models pass: the cart–pendulum (unstable, reachable), an
    /// unreachable integrator (marginal, accepted), a reachable chain of integrators.
    #[test]
    fn reachable_or_marginal_modes_pass() {
        let ts = 0.05;
        let a = d(
            4,
            4,
            &[
                1.0,
                ts,
                0.0,
                0.0,
                0.0,
                1.0,
                -0.981 * ts,
                0.0,
                0.0,
                0.0,
                1.0,
                ts,
                0.0,
                0.0,
                21.582 * ts,
                1.0,
            ],
        );
        let b = d(4, 1, &[0.0, ts, 0.0, -2.0 * ts]);
        assert!(blind_modes(&a, &b, &DMatrix::identity(4, 4)).is_empty());
        let a = d(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        let b = d(2, 1, &[1.0, 0.0]);
        assert!(blind_modes(&a, &b, &DMatrix::identity(2, 2)).is_empty());
        let a = d(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        let b = d(2, 1, &[0.0, 1.0]);
        assert!(blind_modes(&a, &b, &d(2, 2, &[1.0, 0.0, 0.0, 0.0])).is_empty());
    }
}
