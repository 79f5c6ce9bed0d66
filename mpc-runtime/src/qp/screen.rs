//! Screening the unconstrained optimum of a parametric QP without evaluating its rows.
//!
//! In MPC the unconstrained optimum z_unc = K_p p + k0 (K_p = −H⁻¹F_p, (2.136)) is often
//! feasible, and then it is the answer. Checking it against the m_in rows W z ≤ v (2.118) costs
//! a product with an m_in×np matrix — for the oscillating masses 720×12, eight times the
//! F_x·x0 product of the cost. The slack of row i is affine in the parameter vector p:
//!
//! ```text
//! s_i(p) = v_i(p) − (W z_unc(p))_i = D_i p + c_i,   D = V_p − W K_p,   c = v0 − W k0
//! ```
//!
//! so with r = min_i s_i(p̂)/‖D_i‖ at a reference point p̂ where every slack is positive, every
//! p with ‖p − p̂‖ < r has every slack positive (each row's slack drops by at most ‖D_i‖·‖p − p̂‖,
//! Cauchy–Schwarz). [`Screen::certify`] tests that ball in O(np); only when p leaves it are the
//! slacks evaluated again (O(m_in·np)) and the ball re-centred on p. Rounding is accounted for:
//! the slacks used for the radius are lowered by a bound on their rounding error and the radius
//! is shrunk by a relative margin, so a certified optimum is feasible in exact arithmetic up to
//! that margin. Allocation-free, `no_std`.

use crate::Real;
use crate::linalg::{row_dots, row_dots_by, row_dots_where};

/// Length of the workspace [`Screen::new`] needs (none without rows): slacks, inverse row
/// norms, row sums of |V_p| + |W K_p| (m_in each), the reference point (np) and the radius.
pub const fn work_len(m_in: usize, np: usize) -> usize {
    3 * m_in + np + 1
}

/// How [`Screen::certify`] decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Screened {
    /// p is inside the certified ball (or there are no rows): every row is met, nothing was
    /// evaluated.
    Ball,
    /// The rows were evaluated at p (and the ball re-centred there); `feasible` says whether
    /// every slack is positive.
    Rows {
        /// Every row met at the unconstrained optimum.
        feasible: bool,
    },
    /// The tables are inconsistent (e.g. no W K_p table for the rows, or a wrong length of p):
    /// the caller must check the rows.
    Unavailable,
}

impl Screened {
    /// True when the unconstrained optimum meets every row.
    pub const fn feasible(self) -> bool {
        matches!(self, Screened::Ball | Screened::Rows { feasible: true })
    }
}

/// The ball screen of the rows W z_unc(p) ≤ v(p) (see the module docs).
#[derive(Debug)]
pub struct Screen<'a, T> {
    ok: bool,
    wk_p: &'a [T],
    wk0: &'a [T],
    v_p: &'a [T],
    v0: &'a [T],
    np: usize,
    m_in: usize,
    work: &'a mut [T],
}

/// y = M x + c with M rows×k row-major (c empty: zero; else only its rows are written), by
/// [`row_dots`]: each row's sum bit-identical to `dot(row, x) + c`, the row loop compiled for
/// the width when k ≤ 16.
#[inline]
pub fn affine<T: Real>(m: &[T], x: &[T], c: &[T], rows: usize, k: usize, y: &mut [T]) {
    let rows = rows.min(y.len());
    if c.is_empty() {
        row_dots(m, k, x, rows, |i, s| y[i] = s);
    } else {
        let c = &c[..rows.min(c.len())];
        row_dots(m, k, x, c.len(), |i, s| y[i] = s + c[i]);
    }
}

/// y = M x + c (c empty: zero) where the rows the table `tab` marks as a pair's second
/// ([`super::dense::DenseSolver::is_second_row`]) are the exact negatives of the row before
/// them: those are formed as c_i − (M x)_{i−1} from the first's product (bit-identical to
/// their own product).
pub fn paired<T: Real>(
    m: &[T],
    k: usize,
    x: &[T],
    c: &[T],
    rows: usize,
    tab: &[usize],
    y: &mut [T],
) {
    let rows = rows.min(y.len()).min(tab.len());
    let (y, tab) = (&mut y[..rows], &tab[..rows]);
    let second = |i: usize| i < rows && super::ldp::is_second(tab[i]);
    // Each product forms its row and, when the next row is its pair's second, that one too.
    if c.len() >= rows {
        let c = &c[..rows];
        row_dots_by(m, k, x, rows, 0, |i, s| {
            y[i] = s + c[i];
            if second(i + 1) {
                y[i + 1] = c[i + 1] - s;
                return i + 2;
            }
            i + 1
        });
    } else {
        let c_at = |i: usize| c.get(i).copied().unwrap_or(T::zero());
        row_dots_by(m, k, x, rows, 0, |i, s| {
            y[i] = if c.is_empty() { s } else { s + c_at(i) };
            if second(i + 1) {
                y[i + 1] = if c.is_empty() { -s } else { c_at(i + 1) - s };
                return i + 2;
            }
            i + 1
        });
    }
}

/// Whether every pair of W's row table (a row and its exact negation) is a pair of each
/// parameter table (rows of `np` entries) and of the constants `c` (when given): then the second
/// row's product is the exact negation of the first's ([`paired`]).
pub fn pairs_extend<T: Real>(tab: &[usize], tables: &[&[T]], c: &[T], np: usize) -> bool {
    let m = tab.len();
    let negated = |t: &[T], i: usize, k: usize| {
        t.len() >= (i + 2) * k
            && t[i * k..(i + 1) * k]
                .iter()
                .zip(&t[(i + 1) * k..(i + 2) * k])
                .all(|(a, b)| *a == -*b)
    };
    (0..m.saturating_sub(1))
        .filter(|&i| super::ldp::is_second(tab[i + 1]))
        .all(|i| tables.iter().all(|t| negated(t, i, np)) && (c.is_empty() || negated(c, i, 1)))
}

/// [`affine`] (or [`paired`] with the pairs table `tab`) for the rows `pruned` does not mark,
/// `fill` in the marked ones: each computed entry bit-identical to the full product's. A pair's
/// second row is formed from its first when the first is computed, else by its own product.
#[allow(clippy::too_many_arguments)] // the tables of `paired`, the marks and the fill value
pub(crate) fn pruned_rows<T: Real>(
    m: &[T],
    k: usize,
    x: &[T],
    c: &[T],
    rows: usize,
    (tab, pruned): (Option<&[usize]>, &[bool]),
    fill: T,
    y: &mut [T],
) {
    let rows = rows.min(y.len()).min(pruned.len());
    let c_at = |i: usize| c.get(i).copied().unwrap_or(T::zero());
    let second = |i: usize| {
        tab.is_some_and(|t| i > 0 && i < t.len() && super::ldp::is_second(t[i]) && !pruned[i - 1])
    };
    row_dots_where(
        m,
        k,
        x,
        rows,
        |i| pruned[i] || second(i),
        |i, s| {
            y[i] = if c.is_empty() { s } else { s + c_at(i) };
            if i + 1 < rows && second(i + 1) && !pruned[i + 1] {
                y[i + 1] = if c.is_empty() { -s } else { c_at(i + 1) - s };
            }
        },
    );
    for (y, _) in y[..rows].iter_mut().zip(pruned).filter(|(_, p)| **p) {
        *y = fill;
    }
}

/// True when lb ≤ z ≤ ub entrywise (empty bounds: true).
#[inline]
pub fn within<T: Real>(z: &[T], lb: &[T], ub: &[T]) -> bool {
    if lb.is_empty() {
        return true;
    }
    let mut ok = true;
    for ((z, l), u) in z.iter().zip(lb).zip(ub) {
        ok &= *l <= *z && *z <= *u;
    }
    ok
}

/// Whether the tables fit together (W K_p and V_p m_in×np, W k0 of length m_in) and the
/// workspace is long enough: the one check of [`Screen::new`] and [`Screen::attach`].
fn consistent<T>(wk_p: &[T], wk0: &[T], v_p: &[T], m_in: usize, np: usize, work: usize) -> bool {
    np > 0
        && wk0.len() == m_in
        && wk_p.len() == m_in * np
        && v_p.len() == m_in * np
        && (m_in == 0 || work >= work_len(m_in, np))
}

impl<'a, T: Real> Screen<'a, T> {
    /// A screen on the tables of an MPC problem: W K_p (m_in×np) and W k0, V_p (m_in×np) and
    /// v0, with `work` of [`work_len`]`(m_in, np)` (m_in = `v0.len()`). Computes the row norms
    /// ‖V_p,i − (W K_p)_i‖ once (O(m_in·np)). Empty or inconsistent tables give a screen that
    /// answers [`Screened::Unavailable`].
    pub fn new(
        wk_p: &'a [T],
        wk0: &'a [T],
        v_p: &'a [T],
        v0: &'a [T],
        np: usize,
        work: &'a mut [T],
    ) -> Self {
        let m_in = v0.len();
        let ok = consistent(wk_p, wk0, v_p, m_in, np, work.len());
        let m_in = if ok { m_in } else { 0 };
        if ok && m_in > 0 {
            let (_, rest) = work.split_at_mut(m_in);
            let (inv_nrm, rest) = rest.split_at_mut(m_in);
            for i in 0..m_in {
                let (mut s, mut a) = (T::zero(), T::zero());
                for j in 0..np {
                    let (vv, ww) = (v_p[i * np + j], wk_p[i * np + j]);
                    let d = vv - ww;
                    s += d * d;
                    a += vv.abs() + ww.abs();
                }
                let nrm = s.sqrt();
                // 0 for a row whose slack does not depend on p.
                inv_nrm[i] = if nrm > T::zero() {
                    T::one() / nrm
                } else {
                    T::zero()
                };
                rest[i] = a;
            }
            work[work_len(m_in, np) - 1] = -T::one();
        }
        Screen {
            ok,
            wk_p,
            wk0,
            v_p,
            v0,
            np,
            m_in,
            work,
        }
    }

    /// The screen again on a workspace a [`Screen::new`] on the same tables initialised (kept
    /// between steps, e.g. in a controller struct): no row norms recomputed, the certified ball
    /// kept. O(1).
    pub fn attach(
        wk_p: &'a [T],
        wk0: &'a [T],
        v_p: &'a [T],
        v0: &'a [T],
        np: usize,
        work: &'a mut [T],
    ) -> Self {
        let m_in = v0.len();
        let ok = consistent(wk_p, wk0, v_p, m_in, np, work.len());
        Screen {
            ok,
            wk_p,
            wk0,
            v_p,
            v0,
            np,
            m_in: if ok { m_in } else { 0 },
            work,
        }
    }

    /// Forgets the certified ball (the next call evaluates the rows).
    pub fn reset(&mut self) {
        if self.m_in > 0 {
            let l = work_len(self.m_in, self.np);
            self.work[l - 1] = -T::one();
        }
    }

    /// Whether every row W z_unc(p) ≤ v(p) holds at the unconstrained optimum for parameter
    /// `p` (length np): in O(np) when p is in the certified ball, else by evaluating the
    /// slacks and re-centring the ball on p.
    pub fn certify(&mut self, p: &[T]) -> Screened {
        self.certify_into(p, None, None)
    }

    /// [`Screen::certify`], leaving v = V_p p + v0 and W z_unc = (W K_p) p + W k0 in `rows`
    /// (m_in each) when it evaluates the rows ([`Screened::Rows`]): the right-hand sides the
    /// QP of a step the screen did not certify needs. With `pairs` (the dense solver's row
    /// table whose pairs were checked to be pairs of V_p, W K_p and W k0 as well,
    /// [`super::dense::DenseSolver::parameter_pairs`], m_in entries) a pair's second row is
    /// formed from the first's products (bit-identical: its rows are the exact negatives).
    pub fn certify_into(
        &mut self,
        p: &[T],
        rows: Option<(&mut [T], &mut [T])>,
        pairs: Option<&[usize]>,
    ) -> Screened {
        let (m_in, np) = (self.m_in, self.np);
        if !self.ok || p.len() != np {
            return Screened::Unavailable;
        }
        if m_in == 0 {
            return Screened::Ball;
        }
        let l = work_len(m_in, np);
        let radius = self.work[l - 1];
        if radius > T::zero() {
            let p_ref = &self.work[l - 1 - np..l - 1];
            let mut d2 = T::zero();
            for (a, b) in p.iter().zip(p_ref.iter()) {
                let d = *a - *b;
                d2 += d * d;
            }
            if d2 < radius * radius {
                return Screened::Ball;
            }
        }
        let pairs = pairs.filter(|t| t.len() == m_in);
        let feasible = match rows {
            Some((v, wz)) if v.len() >= m_in && wz.len() >= m_in => self.evaluate(p, v, wz, pairs),
            _ => {
                // The slacks' workspace holds v while W z_unc is subtracted row by row.
                let (v0, wk0, v_p, wk_p) = (self.v0, self.wk0, self.v_p, self.wk_p);
                let slack = &mut self.work[..m_in];
                row_dots(v_p, np, p, m_in, |i, s| slack[i] = s + v0[i]);
                row_dots(wk_p, np, p, m_in, |i, s| slack[i] -= s + wk0[i]);
                self.radius_from_slacks(p)
            }
        };
        Screened::Rows { feasible }
    }

    /// v and W z_unc into the caller's slices (a pair's second row from the first's product
    /// with `pairs`), their difference into the slacks; the radius.
    fn evaluate(&mut self, p: &[T], v: &mut [T], wz: &mut [T], pairs: Option<&[usize]>) -> bool {
        let (m_in, np) = (self.m_in, self.np);
        let (v0, wk0) = (self.v0, self.wk0);
        match pairs {
            Some(tab) => {
                paired(self.v_p, np, p, v0, m_in, tab, v);
                paired(self.wk_p, np, p, wk0, m_in, tab, wz);
            }
            None => {
                row_dots(self.v_p, np, p, m_in, |i, s| v[i] = s + v0[i]);
                row_dots(self.wk_p, np, p, m_in, |i, s| wz[i] = s + wk0[i]);
            }
        }
        for ((s, a), b) in self.work[..m_in].iter_mut().zip(&*v).zip(&*wz) {
            *s = *a - *b;
        }
        self.radius_from_slacks(p)
    }

    /// From the slacks s (in the workspace): each lowered by a bound on its rounding error,
    /// ε(2np + 4)(|v0| + |W k0| + Σ(|V_p| + |W K_p|)·max|p|), the ball's radius
    /// min s/‖D_i‖ re-centred on p; whether every lowered slack is positive.
    fn radius_from_slacks(&mut self, p: &[T]) -> bool {
        let (m_in, np) = (self.m_in, self.np);
        let eps = T::epsilon() * T::lit((2 * np + 4) as f64);
        let mut pmax = T::zero();
        for x in p {
            // NaN propagates (then every slack is NaN as well).
            pmax = if x.abs() > pmax || x.is_nan() {
                x.abs()
            } else {
                pmax
            };
        }
        let (slack, rest) = self.work.split_at_mut(m_in);
        let (inv_nrm, rest) = rest.split_at_mut(m_in);
        let (row_abs, rest) = rest.split_at_mut(m_in);
        let (p_ref, rest) = rest.split_at_mut(np);
        let mut r = T::lit(f64::INFINITY);
        let mut feasible = true;
        for i in 0..m_in {
            let mag = self.v0[i].abs() + self.wk0[i].abs() + row_abs[i] * pmax;
            let s_low = slack[i] - eps * mag;
            slack[i] = s_low;
            if s_low.is_nan() || s_low <= T::zero() {
                // Also catches NaN.
                feasible = false;
            }
            if inv_nrm[i] > T::zero() {
                r = r.min(s_low * inv_nrm[i]);
            }
        }
        p_ref.copy_from_slice(p);
        rest[0] = if feasible && r.is_finite() {
            r * (T::one() - T::lit(1e-9))
        } else if feasible {
            // No row depends on p: every p is certified.
            T::lit(f64::MAX)
        } else {
            -T::one()
        };
        feasible
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::dot;

    /// `affine` is bit-identical to `dot(row, x) + c` row by row, for every width (those
    /// compiled per width, with and without a remainder of the four partial sums, and wider)
    /// and with or without `c`.
    #[test]
    fn affine_is_dot_row_by_row() {
        let mut next = crate::linalg::test_uniform(0x2545_f491_4f6c_dd1du64);
        for k in 1..20 {
            for rows in 1..8 {
                let m: Vec<f64> = (0..rows * k).map(|_| next() * 1e3).collect();
                let x: Vec<f64> = (0..k).map(|_| next()).collect();
                let c: Vec<f64> = (0..rows).map(|_| next()).collect();
                for cc in [&c[..], &[]] {
                    let mut y = vec![0.0; rows];
                    affine(&m, &x, cc, rows, k, &mut y);
                    for r in 0..rows {
                        let d = dot(&m[r * k..(r + 1) * k], &x);
                        let want = if cc.is_empty() { d } else { d + cc[r] };
                        assert_eq!(y[r].to_bits(), want.to_bits(), "k {k} rows {rows} row {r}");
                    }
                }
            }
        }
    }

    /// `paired` gives every row bit-identically to `affine` when each pair's second row is the
    /// exact negation of its first (the pairs at random places, the last row a first row
    /// without its second), for every width (compiled per width and wider) and with `c`
    /// full, short (missing entries read as zero) or empty.
    #[test]
    fn paired_is_affine_on_negated_rows() {
        let mut next = crate::linalg::test_uniform(0x7f4a_7c15_9e37_79b9u64);
        for k in 1..20 {
            for rows in 1..10 {
                let mut m: Vec<f64> = (0..rows * k).map(|_| next() * 1e3).collect();
                let mut tab = vec![0usize; rows];
                let mut i = 0;
                while i < rows {
                    if i + 1 < rows && next() > 0.0 {
                        tab[i] = 1;
                        tab[i + 1] = 2;
                        for j in 0..k {
                            m[(i + 1) * k + j] = -m[i * k + j];
                        }
                        i += 2;
                    } else {
                        i += 1;
                    }
                }
                let x: Vec<f64> = (0..k).map(|_| next()).collect();
                let c: Vec<f64> = (0..rows).map(|_| next()).collect();
                for cc in [&c[..], &c[..rows / 2], &[]] {
                    let (mut y, mut want) = (vec![f64::NAN; rows], vec![0.0; rows]);
                    paired(&m, k, &x, cc, rows, &tab, &mut y);
                    let full: Vec<f64> = if cc.is_empty() {
                        Vec::new()
                    } else {
                        (0..rows)
                            .map(|r| cc.get(r).copied().unwrap_or(0.0))
                            .collect()
                    };
                    affine(&m, &x, &full, rows, k, &mut want);
                    for r in 0..rows {
                        assert_eq!(
                            y[r].to_bits(),
                            want[r].to_bits(),
                            "k {k} rows {rows} row {r}"
                        );
                    }
                }
            }
        }
    }

    /// `certify_into` decides as `certify` on the same sequence of points (its own workspace),
    /// and whenever it evaluates the rows it leaves v = V_p p + v0 and W z_unc = W K_p p + W k0
    /// exactly as `affine` forms them; inside the ball it leaves them untouched. With a table
    /// of pairs (a pair's second row from the first's product) the same, bit for bit.
    #[test]
    fn certify_into_leaves_the_rows_it_evaluates() {
        let (m, np) = (5, 3);
        let mut next = crate::linalg::test_uniform(0x1234_5678_9abc_def1u64);
        let mut wk_p: Vec<f64> = (0..m * np).map(|_| next()).collect();
        let mut v_p: Vec<f64> = (0..m * np).map(|_| next()).collect();
        // Rows 1 and 3 the negatives of rows 0 and 2 (the two sides of a bound), marked in a
        // row table as the dense solver marks pairs (first 1, second 2, single 0).
        for (a, b) in [(0, 1), (2, 3)] {
            for j in 0..np {
                wk_p[b * np + j] = -wk_p[a * np + j];
                v_p[b * np + j] = -v_p[a * np + j];
            }
        }
        let tab = [1usize, 2, 1, 2, 0];
        let wk0: Vec<f64> = (0..m).map(|_| next()).collect();
        let v0: Vec<f64> = (0..m).map(|_| 2.0 + next()).collect();
        let mut wk0 = wk0;
        wk0[1] = -wk0[0];
        wk0[3] = -wk0[2];
        let (mut w1, mut w2) = (vec![0.0; work_len(m, np)], vec![0.0; work_len(m, np)]);
        let mut w3 = w2.clone();
        let mut a = Screen::new(&wk_p, &wk0, &v_p, &v0, np, &mut w1);
        let mut b = Screen::new(&wk_p, &wk0, &v_p, &v0, np, &mut w2);
        let mut c = Screen::new(&wk_p, &wk0, &v_p, &v0, np, &mut w3);
        let (mut evaluated, mut ball) = (0, 0);
        let mut p = vec![0.0; np];
        for k in 0..400 {
            // Small moves (often inside the ball) and every fourth a jump (outside it).
            let scale = if k % 4 == 0 { 2.0 } else { 0.05 };
            for x in p.iter_mut() {
                *x = (*x + scale * next()).clamp(-3.0, 3.0);
            }
            let (mut v, mut wz) = (vec![f64::NAN; m], vec![f64::NAN; m]);
            let got = b.certify_into(&p, Some((&mut v, &mut wz)), None);
            assert_eq!(got, a.certify(&p));
            let (mut vp, mut wzp) = (vec![f64::NAN; m], vec![f64::NAN; m]);
            assert_eq!(
                c.certify_into(&p, Some((&mut vp, &mut wzp)), Some(&tab)),
                got
            );
            let same =
                |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same(&v, &vp) && same(&wz, &wzp), "pairs: {v:?} {vp:?}");
            if let Screened::Rows { .. } = got {
                evaluated += 1;
                let (mut ve, mut wze) = (vec![0.0; m], vec![0.0; m]);
                affine(&v_p, &p, &v0, m, np, &mut ve);
                affine(&wk_p, &p, &wk0, m, np, &mut wze);
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!((bits(&v), bits(&wz)), (bits(&ve), bits(&wze)));
            } else {
                ball += 1;
                assert!(v.iter().chain(&wz).all(|x| x.is_nan()));
            }
        }
        assert!(evaluated > 20 && ball > 20, "{evaluated} {ball}");
    }

    /// Rows: z ≤ 1 − p (one row, z_unc = p): slack 1 − 2p.
    #[test]
    fn ball_then_rows() {
        let (wk_p, wk0) = ([1.0], [0.0]);
        let (v_p, v0) = ([-1.0], [1.0]);
        let mut w = [0.0; work_len(1, 1)];
        let mut s = Screen::new(&wk_p, &wk0, &v_p, &v0, 1, &mut w);
        assert_eq!(s.certify(&[0.0]), Screened::Rows { feasible: true });
        // radius 1/2 around 0
        assert_eq!(s.certify(&[0.49]), Screened::Ball);
        assert_eq!(s.certify(&[-0.49]), Screened::Ball);
        assert_eq!(s.certify(&[0.51]), Screened::Rows { feasible: false });
        assert_eq!(s.certify(&[0.3]), Screened::Rows { feasible: true });
        s.reset();
        assert_eq!(s.certify(&[0.3]), Screened::Rows { feasible: true });
        let mut s = Screen::attach(&wk_p, &wk0, &v_p, &v0, 1, &mut w);
        assert_eq!(
            s.certify(&[0.31]),
            Screened::Ball,
            "the ball survives re-attaching"
        );
        let mut s = Screen::attach(&wk_p, &wk0, &v_p, &v0, 1, &mut w);
        assert_eq!(s.certify(&[f64::NAN]), Screened::Rows { feasible: false });
    }

    #[test]
    fn never_certifies_an_infeasible_point() {
        // Three rows in p ∈ R²; check random points against the exact slacks.
        let wk_p = [1.0, 0.5, -0.3, 2.0, 0.0, 0.0];
        let wk0 = [0.1, -0.2, 0.0];
        let v_p = [0.0, 0.0, 0.2, -1.0, 1.0, 1.0];
        let v0 = [1.0, 1.5, 2.0];
        let mut w = [0.0; work_len(3, 2)];
        let mut s = Screen::new(&wk_p, &wk0, &v_p, &v0, 2, &mut w);
        let mut seed = 7u64;
        let mut balls = 0;
        for _ in 0..2000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            let a = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4;
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            let b = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4;
            let p = [a, b];
            let exact = (0..3).all(|i| {
                let s = v_p[2 * i] * a + v_p[2 * i + 1] * b + v0[i]
                    - (wk_p[2 * i] * a + wk_p[2 * i + 1] * b + wk0[i]);
                s > 0.0
            });
            let got = s.certify(&p);
            if got == Screened::Ball {
                balls += 1;
            }
            if got.feasible() {
                assert!(exact, "certified an infeasible point {p:?}");
            }
        }
        assert!(balls > 0, "the ball was never used");
    }

    #[test]
    fn bad_tables_are_unavailable() {
        let mut w = [0.0; 8];
        let mut s = Screen::new(&[1.0], &[0.0, 1.0], &[1.0], &[1.0], 1, &mut w);
        assert_eq!(s.certify(&[0.0]), Screened::Unavailable);
        let mut w = [0.0; 8];
        let mut s = Screen::new(&[1.0], &[0.0], &[1.0], &[1.0], 1, &mut w);
        assert_eq!(s.certify(&[0.0, 1.0]), Screened::Unavailable);
        let mut w: [f64; 0] = [];
        let mut s = Screen::new(&[], &[], &[], &[], 1, &mut w);
        assert_eq!(s.certify(&[3.0]), Screened::Ball, "no rows: always met");
    }
}
