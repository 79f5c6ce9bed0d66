//! The fixed-size unconstrained path of a generated controller.
//!
//! When the unconstrained optimum (2.136) meets every constraint it is the QP's answer, and a
//! step costs one product with the gain. With the references constant between steps the
//! optimum splits into a part linear in the measured state and a part that is not:
//!
//! ```text
//! z_unc = K_p p + k0 = K_x x(0) + z_off,     z_off = K_r [x_r; u_r] + k0,
//! ```
//!
//! where K_x are the columns of K_p = −H⁻¹F_p for x(0) and K_r the others. The slacks of the
//! inequality rows W z ≤ v (2.118) at z_unc split the same way (see [`crate::qp::screen`]):
//!
//! ```text
//! s = v − W z_unc = D_x x(0) + s_off,     D = V_p − W K_p,   s_off = D_r [x_r; u_r] + v0 − W k0.
//! ```
//!
//! Bounds on a predicted state or output come in pairs, y ≤ y_max and −y ≤ −y_min, whose rows
//! of D are exact negatives: then s_j = (s_off,i + s_off,j) − s_i, so only one row of each pair
//! is multiplied out and the pair is tested as 0 < s_i < cap_i. `#[linear_mpc]` emits K_x and
//! the first rows of the pairs of D_x (with the rows that have no partner) by columns as
//! fixed-size arrays ([`FixedTables`]); the controller keeps z_off, s_off and the caps in a
//! [`FixedState`], recomputed only when a reference changes ([`FixedState::set_references`]).
//!
//! A step on this path ([`try_unconstrained`]) is, in the common case, an O(NX) ball test and
//! the NZ×NX product K_x x(0) — nothing else. Every simple bound (rows with D = ∓K_x) and every
//! row is certified in the ball ‖W(x − x_c)‖ < r, r = min_i s_i(x_c)/‖D_i W⁻¹‖ over bounds and
//! rows (a slack drops by at most ‖D_i W⁻¹‖·‖W(x − x_c)‖, Cauchy–Schwarz). The scaling
//! W = diag(w), w_j = max_i |D_ij| over the bounded entries of K_x and the rows of D_x, makes the
//! ball long in the directions the slacks hardly see (AFTI-16's drifting, uncosted airspeed
//! would leave a round ball at every step). Outside the ball the distances to the bounds are
//! computed with the product (fused, in register blocks of eight rows) and the rows by a second
//! fixed-size product — unless the rows' own ball (centred where they were last evaluated, not
//! limited by the bounds, so much larger) still holds x: then their radius around x is at least
//! that radius minus the distance, and nothing is evaluated. Both balls are re-centred on x.
//! The rows are evaluated (and their ball kept) also on steps whose bounds fail: the QP solve
//! that follows costs far more, and the ball is ready for the unconstrained steps to come. The
//! sizes are const generics, so the compiler unrolls and vectorises the products for each
//! controller. Anything else — a bound or row met, a state entry beyond ±[`X_MAX`] or not
//! finite — sends the step to the general path of [`super::step`], which decides.
//!
//! The tests are strict (lb < z < ub, s > 0, and the radii shrunk by 1e-9 relative) on values
//! computed in floating point: a certified optimum can miss a row only by rounding, orders of
//! magnitude inside the QP solver's feasibility tolerance (`QpSettings::tol_feas`, 1e-9 relative
//! in f64), by which the general path would return the same z. Overflow is excluded: the
//! emitted gains are at most [`GAIN_MAX`] in magnitude, the state at most [`X_MAX`], and the
//! offsets at most [`OFFSET_MAX`] (else [`FixedState::usable`] is false), so every product
//! and slack is finite and no NaN can slip through a comparison.

use super::MpcData;
use crate::Real;

/// Largest |x(0)_j| taken on this path; larger states take the general path.
pub const X_MAX: f64 = 1e15;
/// Largest |entry| of K_x and D_x for which `#[linear_mpc]` emits this path.
pub const GAIN_MAX: f64 = 1e15;
/// Largest |entry| of z_off, s_off and the caps for which the path is used.
pub const OFFSET_MAX: f64 = 1e30;
/// The scale 1/‖·‖ of a bound or row that does not depend on x(0): it never limits the ball
/// (its distance is checked when the ball is centred, and cannot change inside it).
pub const INV_FREE: f64 = 1e30;
/// No partner row.
pub const NO_PAIR: usize = usize::MAX;

/// The tables of the fixed-size path of a controller with NX states, NZ decision variables and
/// MI screened rows (one per pair of opposite rows), all borrowed from compile-time constants.
#[derive(Debug, Clone, Copy)]
pub struct FixedTables<'a, T, const NX: usize, const NZ: usize, const MI: usize> {
    /// K_x by columns: `k_x[j][i]` = (K_p)_{i j}, the gain of x(0)_j in the unconstrained
    /// optimum (2.136).
    pub k_x: &'a [[T; NZ]; NX],
    /// D_x by columns, screened rows only: `d_x[j][k]` = (V_p − W K_p) at row `row[k]`, column j.
    pub d_x: &'a [[T; MI]; NX],
    /// 1/‖D_x W⁻¹‖ of row `row[k]` in the ball's scaled norm ([`INV_FREE`] for a row whose
    /// slack does not depend on x(0)).
    pub inv_norm: &'a [T; MI],
    /// 1/‖K_x,i W⁻¹‖ per entry of z, for the distances to its bounds in the ball.
    pub inv_norm_z: &'a [T; NZ],
    /// The ball's scaling W = diag(w): w_j = max |entry| of column j of K_x (bounded entries)
    /// and D_x, so a state coordinate that moves the bounded quantities little counts little
    /// (0: it moves none).
    pub ball_w: &'a [T; NX],
    /// The row of W z ≤ v each screened row is.
    pub row: &'a [usize; MI],
    /// Its opposite row (D of that row = −D of `row[k]`), or [`NO_PAIR`].
    pub pair: &'a [usize; MI],
}

/// The simple bounds lb ≤ z ≤ ub (2.119) the fixed path tests: the input bounds over the
/// horizon (±1e30 where there is none), kept by the controller (they change at run time,
/// [`super::limits`]).
#[derive(Debug, Clone, Copy)]
pub struct FixedBounds<'a, T, const NZ: usize> {
    /// Lower bounds.
    pub lb: &'a [T; NZ],
    /// Upper bounds.
    pub ub: &'a [T; NZ],
}

/// The [`FixedTables`] of a generated controller for one float type.
pub trait Fixed<T: 'static, const NX: usize, const NZ: usize, const MI: usize> {
    /// The tables, borrowed from `'static` constants.
    const FIXED: FixedTables<'static, T, NX, NZ, MI>;
}

/// What the fixed-size path keeps between steps: the parts of z_unc and of the slacks that do
/// not depend on x(0), and the certified ball.
#[derive(Debug, Clone, Copy)]
pub struct FixedState<T, const NX: usize, const NZ: usize, const MI: usize> {
    /// z_off = K_r [x_r; u_r] + k0.
    pub z_off: [T; NZ],
    /// s_off of the screened rows: D_r [x_r; u_r] + v0 − W k0.
    pub s_off: [T; MI],
    /// cap = s_off,row + s_off,pair: the pair's slacks are s and cap − s (∞ without a pair).
    pub cap: [T; MI],
    /// Centre x_c of the certified ball (bounds and rows).
    pub centre: [T; NX],
    /// Its radius; negative: no ball.
    pub radius: T,
    /// Centre of the rows' own ball: where their slacks were last evaluated.
    pub row_centre: [T; NX],
    /// Its radius (rows only, so usually much larger); negative: none.
    pub row_radius: T,
    /// Whether the offsets are within ±[`OFFSET_MAX`] (else the path is not used).
    pub usable: bool,
}

impl<T: Real, const NX: usize, const NZ: usize, const MI: usize> FixedState<T, NX, NZ, MI> {
    /// The state for the references (x_r, u_r) (see [`FixedState::set_references`]).
    pub fn new(
        data: &MpcData<'_, T>,
        tables: &FixedTables<'_, T, NX, NZ, MI>,
        x_ref: &[T],
        u_ref: &[T],
    ) -> Self {
        let mut s = FixedState {
            z_off: [T::zero(); NZ],
            s_off: [T::zero(); MI],
            cap: [T::zero(); MI],
            centre: [T::zero(); NX],
            radius: -T::one(),
            row_centre: [T::zero(); NX],
            row_radius: -T::one(),
            usable: false,
        };
        s.set_references(data, tables, x_ref, u_ref);
        s
    }

    /// Recomputes z_off, s_off and the caps for new references (their columns of K_p and of
    /// V_p − W K_p times the references, placed as `data.layout` says) and forgets the ball.
    /// References of a wrong length count as absent.
    pub fn set_references(
        &mut self,
        data: &MpcData<'_, T>,
        tables: &FixedTables<'_, T, NX, NZ, MI>,
        x_ref: &[T],
        u_ref: &[T],
    ) {
        let (n, m, np) = (data.nx, data.nu, data.np);
        let tail = |row: &[T]| {
            let mut s = T::zero();
            if let (Some(at), true) = (data.layout.x_ref, x_ref.len() == n) {
                s += crate::linalg::dot(&row[at..at + n], x_ref);
            }
            if let (Some(at), true) = (data.layout.u_ref, u_ref.len() == m) {
                s += crate::linalg::dot(&row[at..at + m], u_ref);
            }
            s
        };
        let at = |v: &[T], i: usize| if v.is_empty() { T::zero() } else { v[i] };
        let (k_p, k0) = (data.cost.k_p, data.cost.k0.unwrap_or(&[]));
        let mut ok = k_p.len() >= NZ * np;
        for (i, o) in self.z_off.iter_mut().enumerate() {
            *o = if ok {
                at(k0, i) + tail(&k_p[i * np..(i + 1) * np])
            } else {
                T::zero()
            };
        }
        let rows = data.dims.m_in;
        let slack_off = |i: usize| -> Option<T> {
            let r = data.ineq?;
            if i >= rows || r.v_p.len() < rows * np || r.wk_p.len() < rows * np {
                return None;
            }
            let (vr, wr) = (&r.v_p[i * np..(i + 1) * np], &r.wk_p[i * np..(i + 1) * np]);
            Some((at(r.v0, i) - at(r.wk0, i)) + (tail(vr) - tail(wr)))
        };
        // A slack or cap above OFFSET_MAX (a bound lifted at run time, stored as 1e30) is kept
        // at OFFSET_MAX: a smaller slack or cap only certifies less, never wrongly. (A row with
        // no pair keeps its infinite cap.)
        let lim = T::lit(OFFSET_MAX);
        for k in 0..MI {
            let s = slack_off(tables.row[k]);
            let c = if tables.pair[k] == NO_PAIR {
                Some(T::infinity())
            } else {
                match (s, slack_off(tables.pair[k])) {
                    (Some(a), Some(b)) => Some((a + b).min(lim)),
                    _ => None,
                }
            };
            ok &= s.is_some() && c.is_some();
            self.s_off[k] = s.unwrap_or(T::zero()).min(lim);
            self.cap[k] = c.unwrap_or(T::zero());
        }
        let small = |v: &T| v.abs() <= lim;
        self.usable = ok
            && self.z_off.iter().all(small)
            && self.s_off.iter().all(small)
            && self
                .cap
                .iter()
                .zip(tables.pair)
                .all(|(c, p)| *p == NO_PAIR || small(c));
        self.forget_ball();
    }

    /// Forgets the certified balls (the next step on this path evaluates bounds and rows).
    pub fn forget_ball(&mut self) {
        self.radius = -T::one();
        self.row_radius = -T::one();
    }
}

/// Rows computed together: eight accumulators stay in registers across the NX columns.
const BLOCK: usize = 8;

/// y = off + Σ_j cols[j]·x_j, entry by entry handed to `f(i, y_i)`: rows in blocks of eight,
/// each block's accumulators running over the NX columns — one pass over the table, the
/// result never stored unless `f` stores it.
#[inline(always)]
fn blocks<T: Real, const NX: usize, const R: usize>(
    cols: &[[T; R]; NX],
    off: &[T; R],
    x: &[T; NX],
    mut f: impl FnMut(usize, T),
) {
    let full = R / BLOCK * BLOCK;
    let mut b = 0;
    while b < full {
        let mut acc = [T::zero(); BLOCK];
        acc.copy_from_slice(&off[b..b + BLOCK]);
        for (col, xj) in cols.iter().zip(x) {
            for (a, k) in acc.iter_mut().zip(&col[b..b + BLOCK]) {
                *a += *k * *xj;
            }
        }
        for (t, a) in acc.iter().enumerate() {
            f(b + t, *a);
        }
        b += BLOCK;
    }
    for i in full..R {
        let mut s = off[i];
        for (col, xj) in cols.iter().zip(x) {
            s += col[i] * *xj;
        }
        f(i, s);
    }
}

/// r > 0 (false for NaN).
#[inline(always)]
fn positive<T: Real>(r: T) -> bool {
    r > T::zero()
}

/// min over the lanes as a tree (three levels instead of a chain of seven).
#[inline(always)]
fn min_lanes<T: Real>(l: &[T; BLOCK]) -> T {
    let m = |a: T, b: T| if b < a { b } else { a };
    m(
        m(m(l[0], l[1]), m(l[2], l[3])),
        m(m(l[4], l[5]), m(l[6], l[7])),
    )
}

/// The whole fixed-size path: true when z = K_x x(0) + z_off, written to `z`, is the QP's
/// optimum — |x(0)_j| ≤ [`X_MAX`] and ≤ [`super::state_limit`] and, certified by the ball or else evaluated (which
/// re-centres the ball on x(0)), lb < z < ub and every row met. False sends the step to the
/// general path (`z` then holds no answer; the ball is kept, it is still a valid certificate).
#[inline(always)]
pub fn try_unconstrained<T: Real, const NX: usize, const NZ: usize, const MI: usize>(
    tables: &FixedTables<'_, T, NX, NZ, MI>,
    bounds: FixedBounds<'_, T, NZ>,
    state: &mut FixedState<T, NX, NZ, MI>,
    x: &[T; NX],
    z: &mut [T; NZ],
) -> bool {
    // Beyond the step's range (`super::state_limit`, below X_MAX) the general path reports
    // the error. NaN fails the comparison too.
    let lim = super::state_limit::<T>().min(T::lit(X_MAX));
    if !(state.usable & x.iter().fold(true, |ok, v| ok & (v.abs() <= lim))) {
        return false;
    }
    let dist2 = |c: &[T; NX]| {
        let mut d2 = T::zero();
        for ((a, c), w) in x.iter().zip(c).zip(tables.ball_w) {
            let d = (*a - *c) * *w;
            d2 += d * d;
        }
        d2
    };
    if state.radius > T::zero() && dist2(&state.centre) < state.radius * state.radius {
        // In the ball: every bound and row holds; only the answer is computed.
        blocks(tables.k_x, &state.z_off, x, |i, v| z[i] = v);
        return true;
    }
    // Outside the ball: the distances to the bounds, each scaled by its 1/‖K_x,i W⁻¹‖; their
    // minimum is the bounds' radius at x, positive iff every bound is met (all values are
    // finite here). One running minimum per block lane, so that the minima do not form one
    // serial chain.
    let (lb, ub, inv_z) = (bounds.lb, bounds.ub, tables.inv_norm_z);
    let mut lanes = [T::infinity(); BLOCK];
    blocks(tables.k_x, &state.z_off, x, |i, v| {
        lane_min(&mut lanes, i, v - lb[i], ub[i] - v, inv_z[i]);
        z[i] = v;
    });
    let r_bounds = min_lanes(&lanes);
    let r_rows = if MI == 0 {
        T::infinity()
    } else {
        // The rows' own ball (centred where they were last evaluated) usually still holds x:
        // then the rows' radius around x is at least its radius minus the distance.
        let d = dist2(&state.row_centre).sqrt();
        if state.row_radius > T::zero() && d < state.row_radius {
            state.row_radius - d
        } else {
            // Evaluate the slacks s, cap − s of each pair, scaled by 1/‖D_x,i W⁻¹‖ — also
            // when a bound is met: the general path's QP solve that follows costs far more, and
            // the rows' ball is then ready for the unconstrained steps to come.
            let (inv, cap) = (tables.inv_norm, &state.cap);
            let mut lanes = [T::infinity(); BLOCK];
            blocks(tables.d_x, &state.s_off, x, |i, s| {
                lane_min(&mut lanes, i, s, cap[i] - s, inv[i]);
            });
            let r = min_lanes(&lanes);
            if !positive(r) {
                return false;
            }
            state.row_centre = *x;
            state.row_radius = certified_radius(r);
            state.row_radius
        }
    };
    if !positive(r_bounds) {
        return false;
    }
    let r = if r_rows < r_bounds { r_rows } else { r_bounds };
    state.centre = *x;
    state.radius = certified_radius(r);
    true
}

/// Lane `i % BLOCK` of a running minimum takes min(a, b)·inv: the scaled distance of one
/// bound pair or row pair.
#[inline(always)]
fn lane_min<T: Real>(lanes: &mut [T; BLOCK], i: usize, a: T, b: T, inv: T) {
    let c = (if b < a { b } else { a }) * inv;
    let l = &mut lanes[i % BLOCK];
    *l = if c < *l { c } else { *l };
}

/// The radius kept for a positive minimum r: shrunk by 1e-9 relative; unbounded when nothing
/// limits it.
#[inline(always)]
fn certified_radius<T: Real>(r: T) -> T {
    if r.is_finite() {
        r * (T::one() - T::lit(1e-9))
    } else {
        T::max_value()
    }
}

/// Converts a compile-time `f64` table of columns to `f32` (for the `f32` instance of
/// [`Fixed`]).
pub const fn cast_cols_f32<const R: usize, const C: usize>(a: &[[f64; R]; C]) -> [[f32; R]; C] {
    let mut out = [[0.0f32; R]; C];
    let mut j = 0;
    while j < C {
        let mut i = 0;
        while i < R {
            out[j][i] = a[j][i] as f32;
            i += 1;
        }
        j += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The path with bounds only (MI = 0), from no ball: z and the verdict against a row-by-row
    /// reference.
    fn check<const NX: usize, const NZ: usize>(
        k: &[[f64; NZ]; NX],
        lb: &[f64; NZ],
        ub: &[f64; NZ],
    ) -> [f64; NZ] {
        let t = FixedTables {
            k_x: k,
            d_x: &[[]; NX],
            inv_norm: &[],
            inv_norm_z: &[1.0; NZ],
            ball_w: &[1.0; NX],
            row: &[],
            pair: &[],
        };
        let mut st = FixedState::<f64, NX, NZ, 0> {
            z_off: core::array::from_fn(|i| 0.1 * i as f64 - 0.3),
            s_off: [],
            cap: [],
            centre: [0.0; NX],
            radius: -1.0,
            row_centre: [0.0; NX],
            row_radius: -1.0,
            usable: true,
        };
        let x: [f64; NX] = core::array::from_fn(|j| 1.0 - 0.7 * j as f64);
        let mut z = [0.0; NZ];
        let ok = try_unconstrained(&t, FixedBounds { lb, ub }, &mut st, &x, &mut z);
        let mut want_ok = true;
        for i in 0..NZ {
            // Reference: row by row.
            let s = st.z_off[i] + (0..NX).map(|j| k[j][i] * x[j]).sum::<f64>();
            assert!((z[i] - s).abs() <= 1e-14 * (1.0 + s.abs()), "row {i}");
            want_ok &= lb[i] < s && s < ub[i];
        }
        assert_eq!(ok, want_ok);
        z
    }

    #[test]
    fn product_and_bounds_match_rows() {
        // NZ below, at and above the block size, with a remainder.
        let k3: [[f64; 3]; 2] = [[1.0, -2.0, 0.5], [0.25, 4.0, -1.0]];
        check(&k3, &[-10.0; 3], &[10.0; 3]);
        check(&k3, &[-10.0; 3], &[0.0; 3]);
        let k19: [[f64; 19]; 3] =
            core::array::from_fn(|j| core::array::from_fn(|i| ((i * 7 + j * 3) % 11) as f64 - 5.0));
        check(&k19, &[-1e30; 19], &[1e30; 19]);
        let mut ub = [1e30; 19];
        ub[17] = -100.0; // in the remainder
        let z = check(&k19, &[-1e30; 19], &ub);
        assert!(z.iter().all(|v| v.is_finite()));
        let mut lb = [-1e30; 19];
        lb[3] = 100.0; // in a block
        check(&k19, &lb, &[1e30; 19]);
    }

    /// The rows test, with the ball in use along a random walk, against the exact slacks.
    #[test]
    fn rows_and_ball_never_certify_an_infeasible_state() {
        // Two states, one variable z = −x0 + 0.5 x1; rows: z ≤ 1 and −z ≤ 1.5, and a row that
        // does not depend on x (slack 3).
        // Rows 1 − z ≥ 0 and 1.5 + z ≥ 0 are a pair (D = ±(1, −0.5)): s = 1 − z, cap 2.5.
        let k_x = [[-1.0], [0.5]];
        let d_x = [[1.0], [-0.5]];
        let nrm = (1.25f64).sqrt();
        let inv_norm = [1.0 / nrm];
        let t = FixedTables {
            k_x: &k_x,
            d_x: &d_x,
            inv_norm: &inv_norm,
            inv_norm_z: &[1.0 / nrm],
            ball_w: &[1.0, 1.0],
            row: &[0],
            pair: &[1],
        };
        let mut st = FixedState::<f64, 2, 1, 1> {
            z_off: [0.0],
            s_off: [1.0],
            cap: [2.5],
            centre: [0.0; 2],
            radius: -1.0,
            row_centre: [0.0; 2],
            row_radius: -1.0,
            usable: true,
        };
        let b = FixedBounds {
            lb: &[-1e30],
            ub: &[1e30],
        };
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 4.0
        };
        let (mut inside, mut evaluated) = (0, 0);
        let mut x = [0.0, 0.0];
        for _ in 0..5000 {
            // A random walk, so that the ball is used.
            x = [x[0] + 0.05 * rnd(), x[1] + 0.05 * rnd()];
            if x[0].abs() > 3.0 {
                x = [0.0, 0.0];
            }
            let before = st.radius;
            let mut z = [0.0];
            let ok = try_unconstrained(&t, b, &mut st, &x, &mut z);
            let zz = -x[0] + 0.5 * x[1];
            let exact = 1.0 - zz > 0.0 && 1.5 + zz > 0.0;
            if ok {
                assert!(exact, "certified an infeasible state {x:?}");
                assert_eq!(z[0], zz);
            } else {
                assert!(!exact || (1.0 - zz).min(1.5 + zz) < 1e-12);
            }
            if before > 0.0 && st.radius == before && ok {
                inside += 1;
            } else {
                evaluated += 1;
            }
        }
        assert!(inside > 1000 && evaluated > 10, "{inside} {evaluated}");
        st.forget_ball();
        assert!(st.radius < 0.0);
        let mut z = [0.0];
        assert!(!try_unconstrained(&t, b, &mut st, &[f64::NAN, 0.0], &mut z));
        assert!(!try_unconstrained(&t, b, &mut st, &[1e300, -1e300], &mut z));
        st.usable = false;
        assert!(!try_unconstrained(&t, b, &mut st, &[0.0, 0.0], &mut z));
    }

    #[test]
    fn f32_cast() {
        let a = [[1.5f64, -2.0], [0.1, 3.0], [7.0, 8.0]];
        let b = cast_cols_f32(&a);
        assert_eq!(b[1][0], 0.1f32);
        assert_eq!(b[2][1], 8.0f32);
    }
}
