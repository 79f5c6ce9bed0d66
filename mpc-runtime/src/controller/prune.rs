//! Rows of W z ≤ v (2.118) that no state of a declared box can make active, proved at compile
//! time and left out of the step while the proof holds.
//!
//! A row w·z ≤ v(p), v(p) = v_p·p + v0, is *implied by the simple bounds* lb ≤ z ≤ ub (2.119)
//! for every parameter vector whose state part x(0) lies in the box [x_lo, x_hi] when
//!
//! ```text
//! sup { w·z : lb ≤ z ≤ ub }  +  margin  ≤  v0 + inf { v_p·p : x(0) ∈ [x_lo, x_hi] },
//! ```
//!
//! both sides in closed form: sup w·z = Σⱼ max(wⱼ lbⱼ, wⱼ ubⱼ) (every bound a nonzero wⱼ meets
//! finite) and inf v_p·p = Σⱼ min(v_p,ⱼ x_lo,ⱼ, v_p,ⱼ x_hi,ⱼ) over the state entries, with v_p
//! zero on every other entry of p (references, disturbance, previous input are not boxed).
//! Such a row is never active: every point the QP can return meets the bounds, so it meets
//! the row with at least `margin` to spare, and the QP without the row has the same optimum
//! (a constraint that holds at the optimum of a relaxation does not change it).
//!
//! The margin, `PRUNE_TOL·(1 + |v0| + Σⱼ |wⱼ|(1 + |bⱼ|) + Σⱼ |v_p,ⱼ x_ⱼ|)` with the bounds bⱼ
//! the row's sup takes, covers the solver's feasibility tolerance on the bounds (a returned z
//! may leave an inactive bound by `tol_feas·(1 + |b|)`, [`MAX_TOL_FEAS`] at most while rows
//! are pruned), the rounding of the tables to `f32`, and the rounding of this evaluation.
//!
//! The proof depends on the limits (v0, lb, ub), which a controller may change at run time:
//! [`holds`] re-checks every pruned row on the new limits (the same [`row_margin`] the compiler
//! ran), and a controller keeps its rows pruned only while it does. A step prunes only when
//! its x(0) lies in the box ([`Pruning::covers`]); any other step solves the full QP.

use crate::Real;
use crate::qp::NO_BOUND;

/// Relative margin a pruned row keeps over the largest value the bounds allow it.
pub const PRUNE_TOL: f64 = 1e-4;

/// The largest solver feasibility tolerance with which rows are pruned (a tenth of the
/// margin): a step with a looser `tol_feas` solves the full QP.
pub const MAX_TOL_FEAS: f64 = 1e-5;

/// The box of states x(0) (in the controller's coordinates) and the rows proved never active
/// for it (`rows[i]`: row i of W z ≤ v is left out of the step).
#[derive(Debug, Clone, Copy)]
pub struct Pruning<'a, T> {
    /// Lower corner of the box (n entries).
    pub x_lo: &'a [T],
    /// Upper corner of the box.
    pub x_hi: &'a [T],
    /// One flag per row of W.
    pub rows: &'a [bool],
}

impl<T: Real> Pruning<'_, T> {
    /// Whether the state part of `p` (its first n entries) lies in the box (NaN: no).
    #[inline]
    pub fn covers(&self, p: &[T]) -> bool {
        let x = &p[..self.x_lo.len().min(p.len())];
        x.len() == self.x_lo.len()
            && x.iter()
                .zip(self.x_lo.iter().zip(self.x_hi))
                .fold(true, |ok, (x, (lo, hi))| ok & (*x >= *lo) & (*x <= *hi))
    }
}

/// The tables one row's proof reads: its row of W (nz), of v_p (np) and its v0.
#[derive(Debug, Clone, Copy)]
pub struct Row<'a, T> {
    /// The row of W.
    pub w: &'a [T],
    /// The row of v_p.
    pub v_p: &'a [T],
    /// Its constant v0.
    pub v0: T,
}

/// |v| below 1e30 (NaN: no).
fn bounded<T: Real>(v: T) -> bool {
    v.abs() < T::lit(NO_BOUND)
}

/// The slack v0 + inf v_p·p − sup w·z − margin by which the row is implied by the bounds
/// `lb`, `ub` for every x(0) in [x_lo, x_hi] (module docs), when it is positive; `None` when
/// the row is not proved so: a nonzero entry of w on an unbounded variable, of v_p on an entry
/// of p beyond the state, the row absent (v0 ≥ 1e30), a box corner not finite or x_lo > x_hi,
/// or anything else not finite.
pub fn row_margin<T: Real>(
    row: Row<'_, T>,
    lb: &[T],
    ub: &[T],
    x_lo: &[T],
    x_hi: &[T],
) -> Option<T> {
    let nx = x_lo.len();
    if row.w.len() > lb.len().min(ub.len()) || x_hi.len() != nx || !bounded(row.v0) {
        return None;
    }
    let corners = x_lo.iter().zip(x_hi);
    if !corners.fold(true, |ok, (lo, hi)| {
        ok & lo.is_finite() & hi.is_finite() & (lo <= hi)
    }) {
        return None;
    }
    if row.v_p.iter().skip(nx).any(|c| *c != T::zero()) {
        return None;
    }
    let (mut sup, mut scale) = (T::zero(), T::one() + row.v0.abs());
    for (j, &wj) in row.w.iter().enumerate() {
        if wj == T::zero() {
            continue;
        }
        let b = if wj > T::zero() { ub[j] } else { lb[j] };
        if !bounded(b) || !wj.is_finite() {
            return None;
        }
        sup += wj * b;
        scale += wj.abs() * (T::one() + b.abs());
    }
    let mut inf = T::zero();
    for (j, &c) in row.v_p.iter().take(nx).enumerate() {
        if c == T::zero() {
            continue;
        }
        let x = if c > T::zero() { x_lo[j] } else { x_hi[j] };
        if !x.is_finite() || !c.is_finite() {
            return None;
        }
        inf += c * x;
        scale += (c * x).abs();
    }
    let slack = row.v0 + inf - sup - T::lit(PRUNE_TOL) * scale;
    (slack > T::zero()).then_some(slack)
}

/// Whether every row `pruning` leaves out is still implied by the bounds `lb`, `ub` with the
/// rows' constants `v0` ([`row_margin`]): the check a controller runs after its limits change.
/// Rows of W are `nz` wide, rows of v_p `np` wide. Mismatched lengths: `false`.
pub fn holds<T: Real>(
    pruning: &Pruning<'_, T>,
    (w, v_p, v0): (&[T], &[T], &[T]),
    (lb, ub): (&[T], &[T]),
    (nz, np): (usize, usize),
) -> bool {
    let m = pruning.rows.len();
    if v0.len() != m || w.len() != m * nz || v_p.len() != m * np {
        return false;
    }
    pruning.rows.iter().enumerate().all(|(i, &pruned)| {
        let row = Row {
            w: &w[i * nz..(i + 1) * nz],
            v_p: &v_p[i * np..(i + 1) * np],
            v0: v0[i],
        };
        !pruned || row_margin(row, lb, ub, pruning.x_lo, pruning.x_hi).is_some()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x(1) = 0.9 x(0) + u(0), |u| ≤ 1: the row x(1) ≤ 3 holds for x(0) ≤ 2 (0.9·2 + 1 = 2.8).
    #[test]
    fn proves_the_rows_the_bounds_imply() {
        let (lb, ub) = ([-1.0, -1.0], [1.0, 1.0]);
        // Row: u(0) ≤ 3 − 0.9 x(0), as W z ≤ v_p p + v0 with p = [x(0)].
        let row = Row {
            w: &[1.0, 0.0],
            v_p: &[-0.9],
            v0: 3.0,
        };
        let m: f64 = row_margin(row, &lb, &ub, &[-2.0], &[2.0]).unwrap();
        assert!((m - (3.0 - 1.8 - 1.0 - 1e-4 * (1.0 + 3.0 + 2.0 + 1.8))).abs() < 1e-12);
        // x(0) up to 2.3: 0.9·2.3 + 1 = 3.07 > 3, not proved.
        assert!(row_margin(row, &lb, &ub, &[-2.0], &[2.3]).is_none());
        // An entry of v_p beyond the state (a reference) is not boxed.
        let r2 = Row {
            v_p: &[-0.9, 0.1],
            ..row
        };
        assert!(row_margin(r2, &lb, &ub, &[-2.0], &[2.0]).is_none());
        // An unbounded variable the row reads.
        assert!(row_margin(row, &[-1.0, -1.0], &[1e30, 1.0], &[-2.0], &[2.0]).is_none());
        // An absent row, a NaN corner.
        assert!(row_margin(Row { v0: 1e30, ..row }, &lb, &ub, &[-2.0], &[2.0]).is_none());
        assert!(row_margin(row, &lb, &ub, &[f64::NAN], &[2.0]).is_none());
    }

    #[test]
    fn covers_and_holds() {
        let pr = Pruning {
            x_lo: &[-1.0, -2.0],
            x_hi: &[1.0, 2.0],
            rows: &[true, false],
        };
        assert!(pr.covers(&[0.5, -2.0, 99.0]));
        assert!(!pr.covers(&[1.5, 0.0, 0.0]));
        assert!(!pr.covers(&[f64::NAN, 0.0, 0.0]));
        // Two rows of one variable, p = [x1, x2]: u ≤ 4 − x1 (pruned), u ≤ 0.5 (kept).
        let (w, v_p) = ([1.0, 1.0], [-1.0, 0.0, 0.0, 0.0]);
        assert!(holds(
            &pr,
            (&w, &v_p, &[4.0, 0.5]),
            (&[-1.0], &[1.0]),
            (1, 2)
        ));
        // A looser input bound breaks the proof: u up to 3.5 > 4 − 1.
        assert!(!holds(
            &pr,
            (&w, &v_p, &[4.0, 0.5]),
            (&[-1.0], &[3.5]),
            (1, 2)
        ));
        assert!(!holds(&pr, (&w, &v_p, &[4.0]), (&[-1.0], &[1.0]), (1, 2)));
    }

    /// Every z in the bounds and x(0) in the box meets a proved row, with the margin.
    #[test]
    fn proved_rows_hold_on_samples() {
        let mut uniform = crate::linalg::test_uniform(0x51_7cc1_b727_220a);
        let mut next = move || uniform() + 0.5;
        let mut proved = 0;
        for _ in 0..2000 {
            let (nz, nx) = (4, 3);
            let w: Vec<f64> = (0..nz).map(|_| 2.0 * next() - 1.0).collect();
            let v_p: Vec<f64> = (0..nx).map(|_| 2.0 * next() - 1.0).collect();
            let v0 = 6.0 * next();
            let lb: Vec<f64> = (0..nz).map(|_| -next()).collect();
            let ub: Vec<f64> = (0..nz).map(|_| next()).collect();
            let x_lo: Vec<f64> = (0..nx).map(|_| -next()).collect();
            let x_hi: Vec<f64> = (0..nx).map(|_| next()).collect();
            let row = Row {
                w: &w,
                v_p: &v_p,
                v0,
            };
            let Some(m) = row_margin(row, &lb, &ub, &x_lo, &x_hi) else {
                continue;
            };
            proved += 1;
            for _ in 0..50 {
                let z: Vec<f64> = (0..nz).map(|j| lb[j] + next() * (ub[j] - lb[j])).collect();
                let x: Vec<f64> = (0..nx)
                    .map(|j| x_lo[j] + next() * (x_hi[j] - x_lo[j]))
                    .collect();
                let lhs: f64 = w.iter().zip(&z).map(|(a, b)| a * b).sum();
                let rhs: f64 = v0 + v_p.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
                assert!(lhs + m <= rhs + 1e-12, "{lhs} + {m} > {rhs}");
            }
        }
        assert!(proved > 200, "{proved}");
    }
}
