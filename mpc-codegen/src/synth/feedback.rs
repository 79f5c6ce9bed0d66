//! The outer loop of a feedback-linearised system: after u = A(x)⁻¹(v − b(x)) every output is a
//! chain of r_i integrators, y_i^(r_i) = v_i (2.143), (2.148), (2.159), (2.174), stabilised by
//! v_i = y_ref,i^(r_i) − Σ_k k_ik (z_ik − y_ref,i^(k)) (2.145), (2.149), (2.160). The tracking
//! error e_i then obeys e^(r) + k_(r−1) e^(r−1) + … + k_0 e = 0, so the gains are the
//! coefficients of the monic polynomial with the desired poles as roots, computed here at
//! compile time.
//!
//! With `integral = true` the loop also integrates the tracking error, ξ̇_i = e_i = y_i − y_ref,i,
//! and v_i gains the term −k_I,i ξ_i. Then ξ obeys
//! ξ^(r+1) + k_(r−1) ξ^(r) + … + k_0 ξ̇ + k_I ξ = 0: the r_i + 1 desired poles give the
//! ascending coefficients [k_I, k_0, …, k_(r−1)] of Π(s − p), and a constant model error
//! (a parameter off its declared value) no longer leaves a steady-state offset: at rest ξ̇ = e = 0.

use crate::analyse::lie::Analysis;
use crate::parse::model::{ModelDecl, OuterLoop, Pole};
use nalgebra::DMatrix;
use syn::spanned::Spanned;

/// The synthesised outer loop.
#[derive(Clone, Debug, PartialEq)]
pub struct OuterGains {
    /// Per output, k_0 … k_(r_i−1).
    pub gains: Vec<Vec<f64>>,
    /// Per output, the closed-loop poles (re, im) of the error dynamics (r_i + 1 of them with
    /// integral action).
    pub poles: Vec<Vec<(f64, f64)>>,
    /// With `integral = true`: per output, the gain k_I of the integrated error ξ_i.
    pub integral: Option<Vec<f64>>,
}

/// Coefficients c_0 … c_(r−1) of Π (s − p) = s^r + c_(r−1) s^(r−1) + … + c_0 (real, since complex
/// poles come in conjugate pairs).
pub fn poly_from_poles(poles: &[Pole]) -> Vec<f64> {
    // Ascending coefficients, leading 1 kept while multiplying.
    let mut c = vec![1.0];
    let mul = |c: &[f64], f: &[f64]| {
        let mut out = vec![0.0; c.len() + f.len() - 1];
        for (i, a) in c.iter().enumerate() {
            for (j, b) in f.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        out
    };
    for p in poles {
        c = match *p {
            Pole::Real(r) => mul(&c, &[-r, 1.0]),
            Pole::Pair { re, im } => mul(&c, &[re * re + im * im, -2.0 * re, 1.0]),
        };
    }
    c.pop();
    c
}

/// Roots (re, im) of s^r + k_(r−1) s^(r−1) + … + k_0, as eigenvalues of the companion matrix.
pub fn roots_of_gains(k: &[f64]) -> Vec<(f64, f64)> {
    let r = k.len();
    if r == 0 {
        return Vec::new();
    }
    let m = DMatrix::from_fn(r, r, |i, j| {
        if i + 1 < r {
            if j == i + 1 { 1.0 } else { 0.0 }
        } else {
            -k[j]
        }
    });
    m.complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect()
}

/// The outer loop from the declaration (`poles` or `gains`), checked against the relative
/// degrees; `None` if none was declared.
pub fn outer_gains(decl: &ModelDecl, an: &Analysis) -> syn::Result<Option<OuterGains>> {
    let integral = decl.integral.is_some();
    let r = an.relative_degree();
    let p = r.len();
    let per_output = |n_lists: usize, span: proc_macro2::Span| -> syn::Result<Vec<usize>> {
        if n_lists == p {
            Ok((0..p).collect())
        } else if n_lists == 1 {
            Ok(vec![0; p])
        } else {
            Err(syn::Error::new(
                span,
                format!(
                    "{n_lists} lists for {p} outputs: give one list for every output, or one per output"
                ),
            ))
        }
    };
    match &decl.outer {
        OuterLoop::None => Ok(None),
        OuterLoop::Poles(lists) => {
            let which = per_output(lists.value.len(), lists.expr.span())?;
            let mut gains = Vec::with_capacity(p);
            let mut poles = Vec::with_capacity(p);
            for (i, &w) in which.iter().enumerate() {
                let list = &lists.value[w];
                let count: usize = list.iter().map(|q| q.count()).sum();
                if integral && count != r[i] + 1 {
                    return Err(syn::Error::new_spanned(
                        &lists.expr,
                        format!(
                            "{count} pole{} given, but output {} has relative degree {} and `integral = true`: \
                             ξ = ∫e obeys ξ^({}) + k_{}·ξ^({}) + … + k_0·ξ' + k_I·ξ = 0, which has {} poles \
                             (a pair `(re, im)` counts as two)",
                            if count == 1 { "" } else { "s" },
                            i + 1,
                            r[i],
                            r[i] + 1,
                            r[i].saturating_sub(1),
                            r[i],
                            r[i] + 1
                        ),
                    ));
                }
                if !integral && count != r[i] {
                    return Err(syn::Error::new_spanned(
                        &lists.expr,
                        format!(
                            "{count} pole{} given, but output {} has relative degree {}: its error obeys \
                             e^({}) + k_{}·e^({}) + … + k_0·e = 0, which has {} poles (a pair `(re, im)` counts as two)",
                            if count == 1 { "" } else { "s" },
                            i + 1,
                            r[i],
                            r[i],
                            r[i].saturating_sub(1),
                            r[i].saturating_sub(1),
                            r[i]
                        ),
                    ));
                }
                let k = poly_from_poles(list);
                if let Some((j, kj)) = k.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(syn::Error::new_spanned(
                        &lists.expr,
                        format!(
                            "the poles of output {} give the gain k_{j} = {kj} (Π(s − p) overflows f64): the outer \
                             loop cannot be emitted; choose poles of moderate size (|p| well below 1e{})",
                            i + 1,
                            308 / k.len().max(1)
                        ),
                    ));
                }
                poles.push(roots_of_gains(&k));
                gains.push(k);
            }
            Ok(Some(split_integral(gains, poles, integral)))
        }
        OuterLoop::Gains(lists) => {
            let which = per_output(lists.value.len(), lists.expr.span())?;
            let mut gains = Vec::with_capacity(p);
            let mut poles = Vec::with_capacity(p);
            for (i, &w) in which.iter().enumerate() {
                let k = lists.value[w].clone();
                if integral && k.len() != r[i] + 1 {
                    return Err(syn::Error::new_spanned(
                        &lists.expr,
                        format!(
                            "{} gain{} given, but output {} has relative degree {} and `integral = true`: give \
                             k_I, k_0 … k_{} ({} gains, k_I first)",
                            k.len(),
                            if k.len() == 1 { "" } else { "s" },
                            i + 1,
                            r[i],
                            r[i].saturating_sub(1),
                            r[i] + 1
                        ),
                    ));
                }
                if !integral && k.len() != r[i] {
                    return Err(syn::Error::new_spanned(
                        &lists.expr,
                        format!(
                            "{} gain{} given, but output {} has relative degree {}: give k_0 … k_{}",
                            k.len(),
                            if k.len() == 1 { "" } else { "s" },
                            i + 1,
                            r[i],
                            r[i].saturating_sub(1)
                        ),
                    ));
                }
                let roots = roots_of_gains(&k);
                if let Some((re, im)) = roots.iter().find(|(re, _)| *re >= -1e-12) {
                    return Err(syn::Error::new_spanned(
                        &lists.expr,
                        format!(
                            "these gains leave output {} unstable: s^{} + … has the root {:.6}{}, and every root \
                             needs a negative real part; give `poles = [...]` to have the gains computed{}",
                            i + 1,
                            k.len(),
                            re,
                            if im.abs() > 1e-12 {
                                format!(" ± {:.6}i", im.abs())
                            } else {
                                String::new()
                            },
                            if integral {
                                " (with `integral = true`: s^(r+1) + k_(r−1)·s^r + … + k_0·s + k_I for [k_I, k_0, …])"
                            } else {
                                ""
                            }
                        ),
                    ));
                }
                poles.push(roots);
                gains.push(k);
            }
            Ok(Some(split_integral(gains, poles, integral)))
        }
    }
}

/// With integral action the ascending coefficients [k_I, k_0, …, k_(r−1)] of each output are
/// split into k_I and the gains of the derivatives; without, they are k_0 … k_(r−1) already.
fn split_integral(
    mut gains: Vec<Vec<f64>>,
    poles: Vec<Vec<(f64, f64)>>,
    integral: bool,
) -> OuterGains {
    let integral = integral.then(|| gains.iter_mut().map(|k| k.remove(0)).collect());
    OuterGains {
        gains,
        poles,
        integral,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_are_polynomial_coefficients() {
        // (s + 2)(s + 3) = s² + 5s + 6
        assert_eq!(
            poly_from_poles(&[Pole::Real(-2.0), Pole::Real(-3.0)]),
            vec![6.0, 5.0]
        );
        // (s + 1 − 2i)(s + 1 + 2i) = s² + 2s + 5
        assert_eq!(
            poly_from_poles(&[Pole::Pair { re: -1.0, im: 2.0 }]),
            vec![5.0, 2.0]
        );
        // (s + 1)³ = s³ + 3s² + 3s + 1
        assert_eq!(poly_from_poles(&[Pole::Real(-1.0); 3]), vec![1.0, 3.0, 3.0]);
        let mut roots = roots_of_gains(&[6.0, 5.0]);
        roots.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!((roots[0].0 + 3.0).abs() < 1e-12 && (roots[1].0 + 2.0).abs() < 1e-12);
        // With integral action the lowest coefficient is k_I: (s + 2)(s + 3)(s + 4).
        let k = poly_from_poles(&[Pole::Real(-2.0), Pole::Real(-3.0), Pole::Real(-4.0)]);
        let o = split_integral(vec![k], Vec::new(), true);
        assert_eq!(
            (o.integral, o.gains),
            (Some(vec![24.0]), vec![vec![26.0, 9.0]])
        );
        let roots = roots_of_gains(&[5.0, 2.0]);
        assert!(
            roots
                .iter()
                .all(|(re, im)| (re + 1.0).abs() < 1e-12 && (im.abs() - 2.0).abs() < 1e-12)
        );
    }
}
