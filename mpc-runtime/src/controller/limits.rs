//! Limits changed at run time (issue 15.3): the input, state, output and rate bounds of a
//! compile-time controller enter its QP only through right-hand sides — the constant part v0
//! of the rows W z ≤ v (2.118) and the simple bounds lb ≤ z ≤ ub (2.119) — so a new bound
//! changes those entries and nothing that was factorised at compile time (H, W, K_p).
//!
//! A controller keeps its limits in one vector
//!
//! ```text
//! b = [u_max; u_min; x_max; x_min; y_max; y_min; du_max; du_min]
//! ```
//!
//! (each block present only when that kind of bound is declared; ±1e30 = none) and each row
//! of W z ≤ v records the one entry of b its v0 comes from: v0_r = +b_i for an upper bound,
//! −b_i for a lower one ([`LimitLayout::sign`]). [`set_limits`] validates the new values of
//! one kind, writes them to b and rebuilds v0 and the input part of lb/ub from b.
//!
//! Weights stay compile-time: they enter H, whose factor L⁻¹ and the gains K_p = −H⁻¹F_p are
//! computed when the controller is compiled; a bound only moves the QP's right-hand sides.
//!
//! Only a bound that was declared finite has rows (or a simple bound) in the QP, so only
//! those can be changed: a finite value where the declaration had none is
//! [`MpcError::UndeclaredBound`]. A declared bound can be lifted at run time (±∞, stored as
//! ±1e30) and restored later.

use super::MpcError;
use crate::Real;
use crate::qp::NO_BOUND;

/// The kind of bound a call changes, and its block of the limits vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// u_min ≤ u(k) ≤ u_max (2.115).
    Input,
    /// x_min ≤ x(k) ≤ x_max.
    State,
    /// y_min ≤ C x(k) ≤ y_max.
    Output,
    /// du_min ≤ u(k) − u(k−1) ≤ du_max.
    Rate,
}

/// The block sizes of a controller's limits vector b (see the module docs): m inputs, and
/// the lengths of the state, output and rate blocks (0 when that kind is not declared).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitLayout {
    /// Inputs m (the input block is always present).
    pub nu: usize,
    /// States with bounds: n, or 0 without state bounds.
    pub nx: usize,
    /// Outputs with bounds: ny, or 0 without output bounds.
    pub ny: usize,
    /// Inputs with rate bounds: m, or 0 without rate bounds.
    pub nr: usize,
}

impl LimitLayout {
    /// Length of b.
    pub const fn len(&self) -> usize {
        2 * (self.nu + self.nx + self.ny + self.nr)
    }

    /// Whether b is empty (no inputs and no bounds).
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Where the upper block of `kind` starts in b, and its length (the lower block follows).
    pub const fn block(&self, kind: LimitKind) -> (usize, usize) {
        match kind {
            LimitKind::Input => (0, self.nu),
            LimitKind::State => (2 * self.nu, self.nx),
            LimitKind::Output => (2 * (self.nu + self.nx), self.ny),
            LimitKind::Rate => (2 * (self.nu + self.nx + self.ny), self.nr),
        }
    }

    /// +1 when entry `i` of b is an upper bound (v0 = b_i), −1 for a lower one (v0 = −b_i).
    pub fn sign<T: Real>(&self, i: usize) -> T {
        let blocks = [
            LimitKind::Input,
            LimitKind::State,
            LimitKind::Output,
            LimitKind::Rate,
        ];
        for kind in blocks {
            let (at, len) = self.block(kind);
            if i < at + len {
                return T::one();
            }
            if i < at + 2 * len {
                return -T::one();
            }
        }
        T::one()
    }
}

/// The compile-time description of a controller's limits: its layout, the declared values
/// (the declaration's b, in the controller's coordinates), the entry of b each row's v0 comes
/// from, and how the inputs' simple bounds repeat over the horizon.
#[derive(Debug, Clone, Copy)]
pub struct LimitTables<'a> {
    /// The blocks of b.
    pub layout: LimitLayout,
    /// b as declared (±1e30 where a bound is not declared).
    pub declared: &'a [f64],
    /// For each row of W z ≤ v, the entry of b its v0 is (signed by [`LimitLayout::sign`]).
    pub row_source: &'a [usize],
    /// Horizon N: the first N·m entries of lb/ub are u_min/u_max repeated per stage, when
    /// `simple_inputs`.
    pub horizon: usize,
    /// Whether the input bounds are simple bounds on z (lb/ub) rather than rows (as with
    /// prestabilisation, where z is not U).
    pub simple_inputs: bool,
}

/// Misuse of the interface (sizes that do not match the tables): a bug in the generated code.
fn dimension(what: &'static str, expected: usize, got: usize) -> MpcError {
    MpcError::Qp(crate::qp::QpError::Dimension {
        what,
        expected,
        got,
    })
}

fn bounded<T: Real>(v: T) -> bool {
    v.abs() < T::lit(NO_BOUND)
}

/// The stored value of a bound: ±∞ (or beyond ±1e30) as ±1e30.
fn stored<T: Real>(v: T) -> T {
    let no = T::lit(NO_BOUND);
    v.max(-no).min(no)
}

/// Checks the new bounds `lo ≤ · ≤ hi` of one kind against the declaration: every entry not
/// NaN, lo_i < +∞, hi_i > −∞, lo_i ≤ hi_i, and finite only where the declaration has that
/// bound. The error's index is into [lo; hi] (lower i, upper len + i).
pub fn check_limits<T: Real>(
    t: &LimitTables<'_>,
    kind: LimitKind,
    lo: &[T],
    hi: &[T],
) -> Result<(), MpcError> {
    let (at, len) = t.layout.block(kind);
    if lo.len() != len || hi.len() != len || t.declared.len() != t.layout.len() {
        return Err(dimension("bounds", len, lo.len().max(hi.len())));
    }
    let no = T::lit(NO_BOUND);
    for i in 0..len {
        let (l, h) = (lo[i], hi[i]);
        if l.is_nan() || l >= no {
            return Err(MpcError::InvalidBound(i));
        }
        if h.is_nan() || h <= -no {
            return Err(MpcError::InvalidBound(len + i));
        }
        if l > h {
            return Err(MpcError::InvalidBound(i));
        }
        if bounded(h) && !bounded(t.declared[at + i]) {
            return Err(MpcError::UndeclaredBound(len + i));
        }
        if bounded(l) && !bounded(t.declared[at + len + i]) {
            return Err(MpcError::UndeclaredBound(i));
        }
    }
    Ok(())
}

/// A controller's limits and the right-hand sides built from them.
pub struct LimitState<'a, T> {
    /// The limits vector b.
    pub b: &'a mut [T],
    /// The constant part v0 of the rows' right-hand side, one per row.
    pub v0: &'a mut [T],
    /// The simple lower bounds on z (empty without simple bounds).
    pub lb: &'a mut [T],
    /// The simple upper bounds on z.
    pub ub: &'a mut [T],
}

/// Sets the bounds of one kind ([`check_limits`] first: on an error nothing changes), then
/// rebuilds from b the rows' constant part `v0` and, with simple input bounds, the first N·m
/// entries of `lb`/`ub`. The caller then forgets whatever certified the old right-hand sides
/// (ball screens, the warm-start active set).
pub fn set_limits<T: Real>(
    t: &LimitTables<'_>,
    kind: LimitKind,
    lo: &[T],
    hi: &[T],
    out: LimitState<'_, T>,
) -> Result<(), MpcError> {
    check_limits(t, kind, lo, hi)?;
    let LimitState { b, v0, lb, ub } = out;
    let n_in = t.layout.nu * t.horizon;
    if b.len() != t.layout.len()
        || v0.len() != t.row_source.len()
        || t.row_source.iter().any(|&i| i >= b.len())
        || (t.simple_inputs && (lb.len() < n_in || ub.len() < n_in))
    {
        return Err(dimension("limits", t.layout.len(), b.len()));
    }
    let (at, len) = t.layout.block(kind);
    for i in 0..len {
        b[at + i] = stored(hi[i]);
        b[at + len + i] = stored(lo[i]);
    }
    for (v, &i) in v0.iter_mut().zip(t.row_source) {
        *v = t.layout.sign::<T>(i) * b[i];
    }
    if t.simple_inputs {
        let m = t.layout.nu;
        for k in 0..t.horizon {
            for j in 0..m {
                ub[k * m + j] = b[j];
                lb[k * m + j] = b[m + j];
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAYOUT: LimitLayout = LimitLayout {
        nu: 1,
        nx: 2,
        ny: 0,
        nr: 1,
    };
    // b = [u_max, u_min, x_max1, x_max2, x_min1, x_min2, du_max, du_min]; x_min2 undeclared.
    const DECLARED: [f64; 8] = [1.0, -1.0, 2.0, 3.0, -2.0, -1e30, 0.5, -0.5];
    // Rows: x1 ≤ 2, −x1 ≤ 2, x2 ≤ 3 (one stage), then the rate rows.
    const SOURCE: [usize; 5] = [2, 4, 3, 6, 7];

    fn tables() -> LimitTables<'static> {
        LimitTables {
            layout: LAYOUT,
            declared: &DECLARED,
            row_source: &SOURCE,
            horizon: 2,
            simple_inputs: true,
        }
    }

    fn st<'a>(
        b: &'a mut [f64],
        v0: &'a mut [f64],
        lb: &'a mut [f64],
        ub: &'a mut [f64],
    ) -> LimitState<'a, f64> {
        LimitState { b, v0, lb, ub }
    }

    #[test]
    fn layout_signs() {
        let s: Vec<f64> = (0..8).map(|i| LAYOUT.sign(i)).collect();
        assert_eq!(s, [1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, -1.0]);
        assert_eq!(LAYOUT.block(LimitKind::Rate), (6, 1));
    }

    #[test]
    fn set_rebuilds_rows_and_simple_bounds() {
        let t = tables();
        let mut b = DECLARED;
        let (mut v0, mut lb, mut ub) = ([0.0; 5], [0.0; 2], [0.0; 2]);
        set_limits(
            &t,
            LimitKind::State,
            &[-1.5, f64::NEG_INFINITY],
            &[1.5, f64::INFINITY],
            st(&mut b, &mut v0, &mut lb, &mut ub),
        )
        .unwrap();
        assert_eq!(v0, [1.5, 1.5, 1e30, 0.5, 0.5]);
        set_limits(
            &t,
            LimitKind::Input,
            &[-0.25],
            &[0.75],
            st(&mut b, &mut v0, &mut lb, &mut ub),
        )
        .unwrap();
        assert_eq!((lb, ub), ([-0.25; 2], [0.75; 2]));
        assert_eq!(&b[..2], &[0.75, -0.25]);
    }

    #[test]
    fn bad_bounds_change_nothing() {
        let t = tables();
        let mut b = DECLARED;
        let (mut v0, mut lb, mut ub) = ([7.0; 5], [7.0; 2], [7.0; 2]);
        let mut set = |lo: [f64; 2], hi: [f64; 2]| {
            set_limits(
                &t,
                LimitKind::State,
                &lo,
                &hi,
                st(&mut b, &mut v0, &mut lb, &mut ub),
            )
        };
        assert_eq!(
            set([f64::NAN, -1.0], [1.0, 1.0]),
            Err(MpcError::InvalidBound(0))
        );
        assert_eq!(
            set([-1.0, -1.0], [1.0, f64::NAN]),
            Err(MpcError::InvalidBound(3))
        );
        assert_eq!(
            set([2.0, -1e31], [1.0, 1.0]),
            Err(MpcError::InvalidBound(0))
        );
        assert_eq!(
            set([f64::INFINITY, -1e31], [f64::INFINITY, 1.0]),
            Err(MpcError::InvalidBound(0))
        );
        assert_eq!(
            set([-1.0, -5.0], [1.0, 1.0]),
            Err(MpcError::UndeclaredBound(1))
        );
        assert_eq!(
            set([-1.0, -1e30], [1.0, f64::NEG_INFINITY]),
            Err(MpcError::InvalidBound(3))
        );
        assert_eq!(b, DECLARED);
        assert_eq!((v0, lb, ub), ([7.0; 5], [7.0; 2], [7.0; 2]));
    }
}
