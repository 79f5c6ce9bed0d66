//! Quadratic programs in the seed's form (2.116)–(2.119), and the solvers behind one interface.
//!
//! ```text
//! minimize    ½ zᵀ H z + Fᵀ z                  (2.116)
//! subject to  G z = q                           (2.117)
//!             W z ≤ v                           (2.118)
//!             z̲ ≤ z ≤ z̄                         (2.119)
//! ```
//!
//! Every part but H and F is optional ([`QpDims`] says which are present). A bound of ±∞, or of
//! magnitude ≥ [`NO_BOUND`] (`1e30`), means "none"; so does an inequality right-hand side
//! `v_i ≥ 1e30`.
//!
//! The data that does not change between solves (H and its factor, G, W) is given once, when the
//! solver is set up; the data that changes at every MPC step (F, q, v, z̲, z̄) is a [`QpStep`]
//! given to [`QpSolver::solve`]. Two solvers implement [`QpSolver`]:
//!
//! - [`dense::DenseSolver`]: an embedded, allocation-free, `no_std` dual active-set method
//!   (Goldfarb–Idnani) that runs on a precomputed inverse factor of H (computed at compile time
//!   for MPC) and warm-starts from the previous active set;
//! - `clarabel::ClarabelQp` (feature `clarabel`): the Clarabel interior-point solver, set up once
//!   and then updated; the baseline and an alternative backend.
//!
//! Matrices are dense, row-major slices with explicit dimensions.

pub mod dense;
mod ldp;
pub mod screen;

#[cfg(feature = "clarabel")]
pub mod clarabel;

use crate::Real;

/// Magnitude from which a bound or right-hand side means "no constraint" (as `±1e30` in the
/// fixtures and in most QP solvers).
pub const NO_BOUND: f64 = 1e30;

/// True when `b` is an upper bound that means "none" (`+∞` or `≥ 1e30`).
#[inline(always)]
pub fn no_upper<T: Real>(b: T) -> bool {
    b >= T::lit(NO_BOUND)
}

/// True when `b` is a lower bound that means "none" (`−∞` or `≤ −1e30`).
#[inline(always)]
pub fn no_lower<T: Real>(b: T) -> bool {
    b <= T::lit(-NO_BOUND)
}

/// The sizes of a QP (2.116)–(2.119).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Default)]
pub struct QpDims {
    /// Number of decision variables (length of z).
    pub n: usize,
    /// Number of equality rows, the rows of G in (2.117).
    pub m_eq: usize,
    /// Number of general inequality rows, the rows of W in (2.118).
    pub m_in: usize,
    /// Whether simple bounds z̲ ≤ z ≤ z̄ (2.119) are present (per-variable "none" allowed).
    pub bounds: bool,
}

impl QpDims {
    /// Sizes of an unconstrained QP with `n` variables.
    pub const fn new(n: usize) -> Self {
        Self {
            n,
            m_eq: 0,
            m_in: 0,
            bounds: false,
        }
    }
    /// Adds `m` equality rows (2.117).
    pub const fn with_eq(mut self, m: usize) -> Self {
        self.m_eq = m;
        self
    }
    /// Adds `m` general inequality rows (2.118).
    pub const fn with_ineq(mut self, m: usize) -> Self {
        self.m_in = m;
        self
    }
    /// Adds simple bounds on every variable (2.119).
    pub const fn with_bounds(mut self) -> Self {
        self.bounds = true;
        self
    }
    /// Number of inequality constraints counting each simple bound side separately.
    pub const fn n_ineq_total(&self) -> usize {
        self.m_in + if self.bounds { 2 * self.n } else { 0 }
    }
}

/// The per-solve data of a QP: the linear term and all right-hand sides.
///
/// Absent parts (per [`QpDims`]) are empty slices. Lengths: `f` n, `q` m_eq, `v` m_in, `lb` and
/// `ub` n when bounds are present.
#[derive(Copy, Clone, Debug)]
pub struct QpStep<'a, T> {
    /// Linear cost term F of (2.116).
    pub f: &'a [T],
    /// Equality right-hand side q of (2.117).
    pub q: &'a [T],
    /// Inequality right-hand side v of (2.118); `≥ 1e30` means the row is inactive.
    pub v: &'a [T],
    /// Lower bounds z̲ of (2.119); `≤ −1e30` means none.
    pub lb: &'a [T],
    /// Upper bounds z̄ of (2.119); `≥ 1e30` means none.
    pub ub: &'a [T],
}

impl<'a, T> QpStep<'a, T> {
    /// A step with only the linear term (unconstrained problem, or constraints without
    /// right-hand sides to set).
    pub const fn new(f: &'a [T]) -> Self {
        Self {
            f,
            q: &[],
            v: &[],
            lb: &[],
            ub: &[],
        }
    }
    /// Sets the equality right-hand side q (2.117).
    pub const fn eq(mut self, q: &'a [T]) -> Self {
        self.q = q;
        self
    }
    /// Sets the inequality right-hand side v (2.118).
    pub const fn ineq(mut self, v: &'a [T]) -> Self {
        self.v = v;
        self
    }
    /// Sets the simple bounds z̲, z̄ (2.119).
    pub const fn bounds(mut self, lb: &'a [T], ub: &'a [T]) -> Self {
        self.lb = lb;
        self.ub = ub;
        self
    }
}

/// The outcome of a solve, named as in Clarabel.rs.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum QpStatus {
    /// An optimal point within the tolerances was found.
    Solved,
    /// The constraints cannot all be satisfied (certified by the method, or bounds crossing).
    PrimalInfeasible,
    /// The iteration limit was reached first; `z` is the last iterate, not an optimum.
    MaxIterations,
    /// The caller's deadline check ([`dense::DenseSolver::until`]) said stop first; `z` is the
    /// last iterate, not an optimum.
    TimeLimit,
    /// The data contained NaN or an infinity where none is allowed; checked before solving.
    NonFiniteData,
    /// The method broke down numerically (ill-conditioning, loss of accuracy); `z` is not
    /// reliable.
    NumericalError,
}

impl QpStatus {
    /// True only for [`QpStatus::Solved`].
    pub const fn is_solved(self) -> bool {
        matches!(self, QpStatus::Solved)
    }
}

/// What a solve reports besides the solution vector.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct QpInfo {
    /// The outcome.
    pub status: QpStatus,
    /// Iterations: active-set changes for the dense solver, interior-point steps for clarabel.
    pub iterations: u32,
    /// Number of constraints active at the returned point (equalities included); 0 for clarabel.
    pub active: usize,
}

impl QpInfo {
    pub(crate) const fn new(status: QpStatus, iterations: u32, active: usize) -> Self {
        Self {
            status,
            iterations,
            active,
        }
    }
}

/// Errors in the use of the API (wrong sizes, invalid setup data), as opposed to outcomes of a
/// solve, which are [`QpStatus`] values.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum QpError {
    /// A slice has the wrong length.
    Dimension {
        /// Which argument (`"h"`, `"f"`, `"w"`, `"work"`, …).
        what: &'static str,
        /// The length required by the dimensions.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// H is not positive definite (its Cholesky factorization failed).
    NotPositiveDefinite,
    /// H is not symmetric.
    NotSymmetric,
    /// The setup data (H, its factor, G or W) contains NaN or an infinity.
    NonFiniteData,
    /// A setting is out of range (e.g. a negative tolerance).
    InvalidSettings(&'static str),
    /// The backend rejected the problem at setup (clarabel).
    Backend,
}

impl core::fmt::Display for QpError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            QpError::Dimension {
                what,
                expected,
                got,
            } => {
                write!(
                    f,
                    "QP argument `{what}` has length {got}, expected {expected}"
                )
            }
            QpError::NotPositiveDefinite => f.write_str("QP Hessian H is not positive definite"),
            QpError::NotSymmetric => f.write_str("QP Hessian H is not symmetric"),
            QpError::NonFiniteData => f.write_str("QP setup data contains NaN or infinity"),
            QpError::InvalidSettings(s) => write!(f, "invalid QP setting: {s}"),
            QpError::Backend => f.write_str("the QP backend rejected the problem"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for QpError {}

pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), QpError> {
    if got == expected {
        Ok(())
    } else {
        Err(QpError::Dimension {
            what,
            expected,
            got,
        })
    }
}

/// Solver settings shared by both backends, with documented defaults.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct QpSettings<T> {
    /// Maximum iterations (active-set changes, or interior-point steps). Default 1000 for
    /// [`QpSettings::dense`], 200 for [`QpSettings::clarabel`] (clarabel's own default). The
    /// dense solver shares it between its two methods (the least-distance one gets half,
    /// Goldfarb–Idnani, from where that stopped, the rest).
    pub max_iter: u32,
    /// Primal feasibility tolerance: a constraint `aᵀz ≤ b` counts as satisfied when
    /// `aᵀz − b ≤ tol_feas·(1 + |b|)`. Default `1e-9` for f64, `1e-5` for f32 (dense); `1e-8`
    /// (clarabel's `tol_feas`).
    pub tol_feas: T,
    /// Duality-gap tolerance (clarabel's `tol_gap_abs` and `tol_gap_rel`). Default `1e-8`.
    /// Unused by the dense solver, whose answer is exact up to rounding once it stops.
    pub tol_gap: T,
    /// Linear-dependence guard of the dense solver: a constraint whose normal has a relative
    /// component `≤ tol_dep` outside the span of the active normals (in the H-metric) is treated as
    /// dependent and never added. Default `√ε` (1.5e-8 for f64).
    pub tol_dep: T,
    /// Start from the previous solve's active set (dense) — kept in the workspace. Default true.
    pub warm_start: bool,
}

impl<T: Real> QpSettings<T> {
    /// Defaults for the dense active-set solver.
    pub fn dense() -> Self {
        let tol_feas = if T::epsilon() > T::lit(1e-10) {
            T::lit(1e-5)
        } else {
            T::lit(1e-9)
        };
        Self {
            max_iter: 1000,
            tol_feas,
            tol_gap: T::lit(1e-8),
            tol_dep: T::epsilon().sqrt(),
            warm_start: true,
        }
    }
    /// Clarabel's defaults (tolerances `1e-8`, 200 iterations).
    pub fn clarabel() -> Self {
        Self {
            max_iter: 200,
            tol_feas: T::lit(1e-8),
            tol_gap: T::lit(1e-8),
            tol_dep: T::epsilon().sqrt(),
            warm_start: false,
        }
    }
    /// Clarabel with gap and feasibility tolerances of `1e-12`: accurate to ~1e-6 on the
    /// benchmark MPC problems (its defaults are off by up to 4e-3 there).
    pub fn clarabel_tight() -> Self {
        Self {
            tol_feas: T::lit(1e-12),
            tol_gap: T::lit(1e-12),
            max_iter: 500,
            ..Self::clarabel()
        }
    }
    /// Checks the settings are usable.
    pub fn validate(&self) -> Result<(), QpError> {
        let ok = |x: T| x.is_finite() && x >= T::zero();
        if !ok(self.tol_feas) {
            return Err(QpError::InvalidSettings("tol_feas must be finite and ≥ 0"));
        }
        if !ok(self.tol_gap) {
            return Err(QpError::InvalidSettings("tol_gap must be finite and ≥ 0"));
        }
        if !ok(self.tol_dep) || self.tol_dep >= T::one() {
            return Err(QpError::InvalidSettings("tol_dep must be in [0, 1)"));
        }
        Ok(())
    }
}

impl<T: Real> Default for QpSettings<T> {
    /// The dense solver's defaults, [`QpSettings::dense`].
    fn default() -> Self {
        Self::dense()
    }
}

/// The common interface of the QP solvers: set up once (constructor of the implementor), then
/// solve repeatedly with new [`QpStep`] data.
pub trait QpSolver<T: Real> {
    /// The problem's sizes.
    fn dims(&self) -> QpDims;
    /// Solves with the per-step data, writing the solution (or last iterate) to `z` (length n).
    ///
    /// `Err` only for misuse (wrong slice lengths); numerical outcomes are in
    /// [`QpInfo::status`]. A result that is not optimal is never reported as
    /// [`QpStatus::Solved`].
    fn solve(&mut self, step: &QpStep<'_, T>, z: &mut [T]) -> Result<QpInfo, QpError>;
}

/// [`check_step_f`] with F required (the interior-point path reads it).
#[cfg(feature = "clarabel")]
pub(crate) fn check_step<T: Real>(dims: &QpDims, s: &QpStep<'_, T>) -> Result<bool, QpError> {
    check_step_f(dims, s, true)
}

/// Checks the per-step data against the dimensions; `Ok(false)` when it contains NaN or an
/// infinity where none is allowed (F and q must be finite; v may be +∞; z̲ may be −∞; z̄ may be
/// +∞). With `need_f` false an empty F is accepted (the least-distance path from a given
/// unconstrained optimum does not read it).
pub(crate) fn check_step_f<T: Real>(
    dims: &QpDims,
    s: &QpStep<'_, T>,
    need_f: bool,
) -> Result<bool, QpError> {
    if need_f || !s.f.is_empty() {
        check_len("f", s.f.len(), dims.n)?;
    }
    check_len("q", s.q.len(), dims.m_eq)?;
    check_len("v", s.v.len(), dims.m_in)?;
    let nb = if dims.bounds { dims.n } else { 0 };
    check_len("lb", s.lb.len(), nb)?;
    check_len("ub", s.ub.len(), nb)?;
    // Branch-free folds (no early exit) so the checks vectorize.
    let all_finite =
        |xs: &[T]| xs.iter().fold(T::zero(), |acc, &x| acc + x * T::zero()) == T::zero();
    let ninf = T::neg_infinity();
    let upper_ok = |xs: &[T]| !xs.iter().fold(false, |b, &x| b | x.is_nan() | (x == ninf));
    let pinf = T::infinity();
    let lower_ok = |xs: &[T]| !xs.iter().fold(false, |b, &x| b | x.is_nan() | (x == pinf));
    let finite =
        all_finite(s.f) && all_finite(s.q) && upper_ok(s.v) && upper_ok(s.ub) && lower_ok(s.lb);
    Ok(finite)
}
