//! The embedded dense QP solver: Goldfarb–Idnani's dual active-set method on a precomputed
//! inverse factor of H, allocation-free, warm-started from the previous active set.
//!
//! Problems without equality rows are solved first by the least-distance dual active-set method
//! with LDLᵀ updates of `qp::ldp` (issue 16, faster); only its *Solved* answers are taken, any
//! other outcome is decided again by the Goldfarb–Idnani method below, starting from the active
//! set the first method reached. The first method gets half of `max_iter` (rounded up), the
//! second what the first left, so `max_iter` bounds the two together (all counted in
//! `QpInfo::iterations`); a solve with a deadline is Goldfarb–Idnani's alone. Goldfarb–Idnani
//! also solves every problem with equality rows. Both share the workspaces ([`work_len`], [`iwork_len`] are the
//! larger of the two layouts) and the constraint ids, so one warm-starts the other.
//!
//! The method solves (2.116)–(2.119) by starting from the unconstrained optimum z = −H⁻¹F and
//! adding violated constraints one at a time (dropping those whose multiplier would turn
//! negative), so every iterate is the optimum of the problem restricted to its active set, and
//! the first feasible iterate is the answer. With H = LLᵀ it keeps `J = L⁻ᵀQ` and an upper
//! triangular `R` with `Jᵀ N_A = [R; 0]` (N_A the active normals), updated by Givens rotations.
//!
//! Split of the work:
//! - **setup** ([`inverse_factor`], once, at compile time for MPC): the inverse Cholesky factor
//!   `L⁻¹` of H, n×n row-major (lower triangular; the transpose of Goldfarb–Idnani's `J₀ = L⁻ᵀ`);
//! - **solve** ([`DenseSolver::solve`], per step): F and the right-hand sides q, v, z̲, z̄.
//!
//! Memory is caller-provided: a `T` workspace of [`work_len`] and a `usize` workspace of
//! [`iwork_len`] elements (both `const fn`, so emitted code declares `[T; work_len(dims)]`). The
//! `usize` workspace also keeps the active set between solves for the warm start; zero-filled
//! means "no previous active set".

use super::{
    QpDims, QpError, QpInfo, QpSettings, QpSolver, QpStatus, QpStep, check_len, check_step_f,
    no_lower, no_upper,
};
use crate::Real;
use crate::linalg::dot;

/// Length of the `T` workspace the dense solver needs: J and R (n² each), eight n-vectors, and
/// per row of W its norm, last slack and the path length at which that slack was computed (to
/// skip rows that cannot have become violated).
pub const fn work_len(dims: QpDims) -> usize {
    let gi = 2 * dims.n * dims.n + 8 * dims.n + 8 + 3 * dims.m_in;
    let ldp = super::ldp::work_len(dims);
    if gi > ldp { gi } else { ldp }
}

/// Length of the `usize` workspace: a header, the active set (kept between solves for the warm
/// start), a scratch copy of it, and one flag per constraint (equalities, rows of W, and both
/// sides of each bound).
pub const fn iwork_len(dims: QpDims) -> usize {
    let gi = HDR + 2 * dims.n + dims.m_eq + dims.n_ineq_total();
    let ldp = super::ldp::iwork_len(dims);
    if gi > ldp { gi } else { ldp }
}

/// iwork header: [active count, factor-valid tag, solves since the factor was rebuilt,
/// row-norms-valid tag].
const HDR: usize = 4;
/// Tag in iwork[3] saying the norms of W's rows are in the workspace.
const NORMS_VALID: usize = 0x3a7c_19e5;
/// Tag in iwork[1] saying J and R in the workspace belong to the active set kept in iwork.
const FACTOR_VALID: usize = 0x6f1d_5e7a;
/// Rebuild J and R from L⁻¹ after this many solves reusing them (bounds rounding drift).
const REFRESH_EVERY: usize = 256;

/// Length of the inverse factor `L⁻¹` of H: n×n.
pub const fn factor_len(n: usize) -> usize {
    n * n
}

/// Computes the inverse Cholesky factor `L⁻¹` (H = LLᵀ) of a symmetric positive definite H
/// (n×n row-major) into `linv` (n×n row-major, lower triangular, zeros above the diagonal).
///
/// This is the setup of the dense solver; for MPC the compiler runs it on H (2.135) and emits
/// `L⁻¹` as a constant. Errors: wrong lengths, non-finite entries, H not symmetric (relative
/// 1e-10), or not positive definite.
pub fn inverse_factor<T: Real>(h: &[T], n: usize, linv: &mut [T]) -> Result<(), QpError> {
    check_len("h", h.len(), n * n)?;
    check_len("linv", linv.len(), n * n)?;
    if h.iter().any(|x| !x.is_finite()) {
        return Err(QpError::NonFiniteData);
    }
    let sym_tol = T::lit(1e-10);
    for i in 0..n {
        for j in 0..i {
            let (a, b) = (h[i * n + j], h[j * n + i]);
            if (a - b).abs() > sym_tol * (a.abs() + b.abs()) {
                return Err(QpError::NotSymmetric);
            }
        }
    }
    // Cholesky H = LLᵀ into linv (lower triangle), with a relative pivot guard on top.
    let l = linv;
    l.copy_from_slice(h);
    crate::linalg::cholesky_in_place(l, n).map_err(|e| match e {
        crate::linalg::LinalgError::NonFinite => QpError::NonFiniteData,
        crate::linalg::LinalgError::Dimension => QpError::Dimension {
            what: "h",
            expected: n * n,
            got: h.len(),
        },
        _ => QpError::NotPositiveDefinite,
    })?;
    let mut max_diag = T::zero();
    for i in 0..n {
        max_diag = max_diag.max(h[i * n + i]);
    }
    let pivot_tol = max_diag * T::epsilon() * T::lit(n as f64);
    for i in 0..n {
        if l[i * n + i] * l[i * n + i] <= pivot_tol {
            return Err(QpError::NotPositiveDefinite);
        }
    }
    // In-place inversion of the lower-triangular L: column by column would need scratch, so
    // invert row by row from the top: Linv[i][j] = −(Σ_{k=j}^{i−1} L[i][k] Linv[k][j]) / L[i][i]
    // for j < i, Linv[i][i] = 1 / L[i][i]. Rows above i already hold Linv, row i still holds L.
    for i in 0..n {
        let lii = l[i * n + i];
        for j in 0..i {
            let mut s = T::zero();
            for k in j..i {
                s += l[i * n + k] * l[k * n + j];
            }
            // Row i entries k in j..i are still L (we write in increasing j, reading k ≥ j:
            // entry k = j is overwritten only after this read).
            l[i * n + j] = -s / lii;
        }
        l[i * n + i] = T::one() / lii;
    }
    Ok(())
}

/// The fixed data of a dense QP: dimensions, the inverse factor of H, G and W.
#[derive(Copy, Clone, Debug)]
pub struct DenseQp<'a, T> {
    dims: QpDims,
    linv: &'a [T],
    g: &'a [T],
    w: &'a [T],
}

impl<'a, T: Real> DenseQp<'a, T> {
    /// Validated setup data: `linv` from [`inverse_factor`] (n×n), G (m_eq×n) and W (m_in×n)
    /// row-major. Checks lengths and finiteness, and that `linv` is lower triangular with a
    /// positive diagonal.
    pub fn new(dims: QpDims, linv: &'a [T], g: &'a [T], w: &'a [T]) -> Result<Self, QpError> {
        let n = dims.n;
        check_len("linv", linv.len(), n * n)?;
        check_len("g", g.len(), dims.m_eq * n)?;
        check_len("w", w.len(), dims.m_in * n)?;
        if linv.iter().chain(g).chain(w).any(|x| !x.is_finite()) {
            return Err(QpError::NonFiniteData);
        }
        for i in 0..n {
            if linv[i * n + i].is_nan()
                || linv[i * n + i] <= T::zero()
                || linv[i * n + i + 1..(i + 1) * n]
                    .iter()
                    .any(|x| *x != T::zero())
            {
                return Err(QpError::NotPositiveDefinite);
            }
        }
        Ok(Self { dims, linv, g, w })
    }

    /// Setup data without validation, for emitted code whose constants the compiler validated
    /// (with [`DenseQp::new`]) at compile time. Lengths are still checked by every solve.
    pub const fn from_validated(dims: QpDims, linv: &'a [T], g: &'a [T], w: &'a [T]) -> Self {
        Self { dims, linv, g, w }
    }

    /// The problem's sizes.
    pub const fn dims(&self) -> QpDims {
        self.dims
    }

    /// The unconstrained optimum z = −H⁻¹F = −L⁻ᵀ(L⁻¹F) (two triangular products).
    pub fn unconstrained(&self, f: &[T], z: &mut [T]) -> Result<(), QpError> {
        let n = self.dims.n;
        check_len("f", f.len(), n)?;
        check_len("z", z.len(), n)?;
        for x in z.iter_mut() {
            *x = T::zero();
        }
        for k in 0..n {
            let row = &self.linv[k * n..k * n + k + 1];
            let wk = dot(row, &f[..k + 1]);
            axpy(-wk, row, &mut z[..k + 1]);
        }
        Ok(())
    }
}

/// The dense Goldfarb–Idnani solver bound to its setup data and caller-provided workspaces.
///
/// Cheap to construct (length checks only), so emitted code can build it at every step from its
/// constant [`DenseQp`] and its own arrays.
///
/// The workspaces carry state between solves: the active set with its J and R (reused as they
/// are when the next solve starts from the same set, rebuilt from L⁻¹ every 256 reuses), and the
/// norms of W's rows. They therefore belong to one [`DenseQp`]: call [`DenseSolver::reset`]
/// before using them with other setup data.
pub struct DenseSolver<'a, T> {
    qp: DenseQp<'a, T>,
    work: &'a mut [T],
    iwork: &'a mut [usize],
    settings: QpSettings<T>,
    /// Caller-supplied deadline check, called before every iteration (see [`DenseSolver::until`]).
    stop: Option<&'a mut dyn FnMut() -> bool>,
    /// Iterations of the last least-distance attempt that did not solve (counted in the answer
    /// of the Goldfarb–Idnani rest, and taken from its budget).
    ldp_iterations: u32,
}

impl<T> core::fmt::Debug for DenseSolver<'_, T>
where
    T: core::fmt::Debug,
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DenseSolver")
            .field("qp", &self.qp)
            .field("settings", &self.settings)
            .field("deadline", &self.stop.is_some())
            .finish_non_exhaustive()
    }
}

impl<'a, T: Real> DenseSolver<'a, T> {
    /// Binds setup data, workspaces (of [`work_len`] and [`iwork_len`]) and settings.
    pub fn new(
        qp: DenseQp<'a, T>,
        work: &'a mut [T],
        iwork: &'a mut [usize],
        settings: QpSettings<T>,
    ) -> Result<Self, QpError> {
        settings.validate()?;
        check_len("work", work.len(), work_len(qp.dims))?;
        check_len("iwork", iwork.len(), iwork_len(qp.dims))?;
        Ok(Self {
            qp,
            work,
            iwork,
            settings,
            stop: None,
            ldp_iterations: 0,
        })
    }

    /// Adds a time budget: `stop` is called before every iteration (active-set change) and,
    /// when it returns true, the solve ends with [`QpStatus::TimeLimit`] (e.g.
    /// `|| Instant::now() >= deadline`, or a read of a hardware timer). As on
    /// [`QpStatus::MaxIterations`], `z` is then the last (dual) iterate — not primal feasible —
    /// and the active set reached is kept for the next solve's warm start, so a run of limited
    /// solves on slowly changing data keeps making progress.
    pub fn until(mut self, stop: &'a mut dyn FnMut() -> bool) -> Self {
        self.stop = Some(stop);
        self
    }

    /// Does at setup what the first solves would otherwise do on the way: the least-distance
    /// method's row tables (norms, pairs, lengths), the rows of H⁻¹ the bounds need and the
    /// cache of the bound columns W H⁻¹eⱼ (O(n³ + m·n²), once per workspace), so no step pays
    /// for them. The answers are the same with or without it; after [`Self::reset`] they are
    /// again computed by the first solves.
    pub fn prepare(&mut self) {
        let dims = self.qp.dims;
        if dims.m_eq == 0 {
            let fx = super::ldp::Fixed {
                dims,
                linv: self.qp.linv,
                w: self.qp.w,
            };
            let work = &mut self.work[..super::ldp::work_len(dims)];
            let iwork = &mut self.iwork[..super::ldp::iwork_len(dims)];
            super::ldp::prepare(&fx, work, iwork);
        }
    }

    /// Forgets the active set kept for the warm start.
    pub fn reset(&mut self) {
        self.iwork[0] = 0;
        self.iwork[1] = 0;
        self.iwork[3] = 0;
    }

    /// Forgets the warm-start active set in an `iwork` of [`iwork_len`] as a solve that ends
    /// at the unconstrained optimum does (the norms of W's rows are kept): for a caller that
    /// certified that optimum itself and skipped the solve.
    pub fn clear_active_set(iwork: &mut [usize]) {
        if iwork.len() >= HDR {
            iwork[0] = 0;
            iwork[1] = 0;
        }
    }

    /// The row table of W kept in an `iwork` of [`iwork_len`] (one entry per row; a pair's
    /// second row, the exact negation of the row before it, is told by [`Self::is_second_row`])
    /// when it is valid (after [`Self::prepare`] or a solve).
    pub fn row_table(iwork: &[usize], dims: QpDims) -> Option<&[usize]> {
        super::ldp::row_table(iwork, dims)
    }

    /// Shifts the kept warm-start active set of an `iwork` by one MPC stage of `stage`
    /// variables (bounds move to the previous stage, rows and the first stage's bounds are
    /// dropped; the next solve rebuilds the factor from the shifted ids).
    pub fn shift_active_set(iwork: &mut [usize], dims: QpDims, stage: usize) {
        if dims.m_eq == 0 {
            super::ldp::shift_active_set(iwork, dims, stage);
        }
    }

    /// Whether an entry of [`Self::row_table`] is the second row of a pair.
    pub fn is_second_row(info: usize) -> bool {
        super::ldp::is_second(info)
    }

    /// Records that the pairs of the row table are pairs of the caller's tables too (e.g. the
    /// right-hand sides' parameter tables of an MPC), so the caller may form a pair's second
    /// right-hand side from the first ([`Self::parameter_pairs`]); forgotten whenever the row
    /// tables are recomputed.
    pub fn set_parameter_pairs(iwork: &mut [usize], dims: QpDims, extend: bool) {
        super::ldp::set_parameter_pairs(iwork, dims, extend);
    }

    /// The row table when it is valid and [`Self::set_parameter_pairs`] said its pairs extend.
    pub fn parameter_pairs(iwork: &[usize], dims: QpDims) -> Option<&[usize]> {
        super::ldp::parameter_pairs(iwork, dims)
    }

    /// Says, in an `iwork` of [`iwork_len`], that the values of rows of W changed since the
    /// last solve while their structure did not: the next solve recomputes the row tables
    /// (norms, pairs, lengths) and rebuilds the factor of the kept active set from its ids,
    /// so the active set still warm-starts the solve (for a caller whose rows depend on the
    /// step's data, e.g. the input limits of the normal-form MPC).
    pub fn rows_changed(iwork: &mut [usize]) {
        if iwork.len() >= HDR {
            iwork[1] = 0;
            if iwork[3] == NORMS_VALID {
                iwork[3] = 0;
            } else {
                // The least-distance tables: recomputed, its rows of H⁻¹ (from L⁻¹ alone) kept.
                super::ldp::rows_changed(iwork);
            }
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &QpSettings<T> {
        &self.settings
    }

    /// The active set of the last solve: constraint ids (`0..m_eq` equalities, then
    /// `m_eq..m_eq+m_in` rows of W, then `n` lower bounds, then `n` upper bounds).
    pub fn active_set(&self) -> &[usize] {
        let n = self.qp.dims.n;
        let q = self.iwork[0].min(n);
        &self.iwork[HDR..HDR + q]
    }

    /// Multipliers of the active set of the last solve, in the order of
    /// [`DenseSolver::active_set`]: `Hz + F = Σ uᵢ nᵢ` with nᵢ the constraint's inward normal
    /// (`−wᵢ` for a row of W, `+eⱼ` for a lower bound, `−eⱼ` for an upper bound, `gᵢ` for an
    /// equality); inequality multipliers are ≥ 0 at a solution.
    pub fn multipliers(&self) -> &[T] {
        let n = self.qp.dims.n;
        let q = self.iwork[0].min(n);
        let u0 = super::ldp::lam_offset(n);
        &self.work[u0..u0 + q]
    }

    /// Solves, starting from a given unconstrained optimum `z_unc = −H⁻¹F` (e.g. `K x0` with K
    /// precomputed at compile time) instead of computing it from F.
    pub fn solve_from_unconstrained(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: &[T],
        z: &mut [T],
    ) -> Result<QpInfo, QpError> {
        check_len("z_unc", z_unc.len(), self.qp.dims.n)?;
        self.solve_impl(step, Some(z_unc), None, z)
    }

    /// As [`DenseSolver::solve_from_unconstrained`], also given `wz_unc = W z_unc` (m_in), so
    /// the feasibility test of the unconstrained optimum costs no product with W (emitted MPC
    /// code gets it as a precomputed matrix times x0).
    pub fn solve_from_unconstrained_rows(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: &[T],
        wz_unc: &[T],
        z: &mut [T],
    ) -> Result<QpInfo, QpError> {
        self.check_unconstrained(z_unc, wz_unc)?;
        self.solve_impl(step, Some(z_unc), Some(wz_unc), z)
    }

    /// The least-distance attempt of [`DenseSolver::solve_from_unconstrained_rows`] alone: the
    /// same checks and the same answer when it solves, without reading F (`step.f` may be
    /// empty), so a caller can leave F unevaluated on the common path. `Ok(Some(info))`: the
    /// QP is decided (solved, or its data not finite); `Ok(None)`: the least-distance form did
    /// not solve it (infeasible, iteration limit, loss of accuracy, or a problem it does not
    /// take: equality rows, a deadline) — then [`DenseSolver::finish_from_unconstrained_rows`]
    /// with F decides it by Goldfarb–Idnani, from the same active set and within the rest of
    /// the iteration budget.
    pub fn try_least_distance(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: &[T],
        wz_unc: &[T],
        z: &mut [T],
    ) -> Result<Option<QpInfo>, QpError> {
        self.check_unconstrained(z_unc, wz_unc)?;
        self.least_distance(step, Some(z_unc), Some(wz_unc), z, false)
    }

    /// After [`DenseSolver::try_least_distance`] returned `None`: the Goldfarb–Idnani solve of
    /// the same QP, now with F in `step`.
    pub fn finish_from_unconstrained_rows(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: &[T],
        wz_unc: &[T],
        z: &mut [T],
    ) -> Result<QpInfo, QpError> {
        self.check_unconstrained(z_unc, wz_unc)?;
        if let Some(info) = self.checked(step, Some(z_unc), z, true)? {
            return Ok(info);
        }
        Ok(self.goldfarb_idnani(step, Some(z_unc), Some(wz_unc), z))
    }

    /// The lengths of a given z_unc (n) and W z_unc (m_in).
    fn check_unconstrained(&self, z_unc: &[T], wz_unc: &[T]) -> Result<(), QpError> {
        check_len("z_unc", z_unc.len(), self.qp.dims.n)?;
        check_len("wz_unc", wz_unc.len(), self.qp.dims.m_in)
    }

    /// The checks of every solve: z's length, the step's (F only when `need_f` or no z_unc is
    /// given), and finite data; `Some` (a NaN answer, the workspace cleared) when it is not.
    fn checked(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: Option<&[T]>,
        z: &mut [T],
        need_f: bool,
    ) -> Result<Option<QpInfo>, QpError> {
        let dims = self.qp.dims;
        check_len("z", z.len(), dims.n)?;
        let need_f = need_f || z_unc.is_none();
        if !check_step_f(&dims, step, need_f)?
            || z_unc.is_some_and(|zu| zu.iter().any(|x| !x.is_finite()))
        {
            return Ok(Some(self.non_finite(z)));
        }
        Ok(None)
    }

    fn solve_impl(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: Option<&[T]>,
        wz_unc: Option<&[T]>,
        z: &mut [T],
    ) -> Result<QpInfo, QpError> {
        if let Some(info) = self.least_distance(step, z_unc, wz_unc, z, true)? {
            return Ok(info);
        }
        Ok(self.goldfarb_idnani(step, z_unc, wz_unc, z))
    }

    /// NaN answer and a cleared workspace for data that is not finite.
    fn non_finite(&mut self, z: &mut [T]) -> QpInfo {
        for x in z.iter_mut() {
            *x = T::nan();
        }
        self.reset();
        QpInfo::new(QpStatus::NonFiniteData, 0, 0)
    }

    /// The checks, then the least-distance attempt where it applies; `None` when the rest is
    /// Goldfarb–Idnani's.
    fn least_distance(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: Option<&[T]>,
        wz_unc: Option<&[T]>,
        z: &mut [T],
        need_f: bool,
    ) -> Result<Option<QpInfo>, QpError> {
        if let Some(info) = self.checked(step, z_unc, z, need_f)? {
            return Ok(Some(info));
        }
        let dims = self.qp.dims;
        self.ldp_iterations = 0;
        // With a deadline (`until`) the solve is Goldfarb–Idnani's alone, which checks it before
        // every iteration; the least-distance path runs only under the iteration limit.
        if dims.m_eq != 0 || self.stop.is_some() {
            return Ok(None);
        }
        let fx = super::ldp::Fixed {
            dims,
            linv: self.qp.linv,
            w: self.qp.w,
        };
        let work = &mut self.work[..super::ldp::work_len(dims)];
        let iwork = &mut self.iwork[..super::ldp::iwork_len(dims)];
        // Half the iteration budget (rounded up) for the least-distance attempt; what it
        // leaves is Goldfarb–Idnani's, so `max_iter` bounds the two together.
        let mut first = self.settings;
        first.max_iter = self.settings.max_iter.div_ceil(2);
        let info = super::ldp::solve(&fx, step, z_unc, wz_unc, work, iwork, &first, z);
        if info.status == QpStatus::Solved {
            return Ok(Some(info));
        }
        self.ldp_iterations = info.iterations;
        // Only a Solved answer of the least-distance form is taken (it is checked on every
        // constraint). Any other outcome — infeasible, iteration limit (in f32 rounding can
        // make it cycle), loss of accuracy (e.g. a huge z_unc cancelled by the step) — is
        // decided again by Goldfarb–Idnani, which evaluates every constraint on its iterate
        // directly. It starts from the same active set (the ids are shared) and leaves the
        // workspace tagged so the next solve rebuilds the least-distance tables and factor.
        self.iwork[1] = 0;
        self.iwork[3] = 0;
        Ok(None)
    }

    /// Goldfarb–Idnani with what the least-distance attempt left of the iteration budget.
    fn goldfarb_idnani(
        &mut self,
        step: &QpStep<'_, T>,
        z_unc: Option<&[T]>,
        wz_unc: Option<&[T]>,
        z: &mut [T],
    ) -> QpInfo {
        let ldp_iterations = core::mem::take(&mut self.ldp_iterations);
        let mut rest = self.settings;
        rest.max_iter = rest.max_iter.saturating_sub(ldp_iterations);
        let mut gi = Gi::new(&self.qp, step, self.work, self.iwork, &rest);
        gi.stop = self.stop.as_deref_mut();
        let mut info = gi.run(z_unc, wz_unc, z);
        info.iterations += ldp_iterations;
        info
    }
}

impl<T: Real> QpSolver<T> for DenseSolver<'_, T> {
    fn dims(&self) -> QpDims {
        self.qp.dims
    }
    fn solve(&mut self, step: &QpStep<'_, T>, z: &mut [T]) -> Result<QpInfo, QpError> {
        self.solve_impl(step, None, None, z)
    }
}

/// y += alpha·x.
#[inline]
pub(crate) fn axpy<T: Real>(alpha: T, x: &[T], y: &mut [T]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * *xi;
    }
}

/// Kind of a constraint id, in the ≥ form `nᵀz ≥ b` the method works with.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Kind {
    /// Row i of G z = q: n = gᵢ, b = qᵢ (multiplier of free sign).
    Eq(usize),
    /// Row i of W z ≤ v: n = −wᵢ, b = −vᵢ.
    Row(usize),
    /// z_j ≥ z̲_j: n = e_j, b = z̲_j.
    Lower(usize),
    /// z_j ≤ z̄_j: n = −e_j, b = −z̄_j.
    Upper(usize),
}

/// One solve's state: slices carved out of the workspaces.
struct Gi<'s, 'a, T> {
    qp: &'s DenseQp<'a, T>,
    st: &'s QpStep<'s, T>,
    set: &'s QpSettings<T>,
    n: usize,
    /// Jᵀ, row-major: row k is column k of J.
    jt: &'s mut [T],
    /// R, n×n row-major, upper triangle of the leading q×q block used.
    r: &'s mut [T],
    d: &'s mut [T],
    zd: &'s mut [T],
    rv: &'s mut [T],
    /// Copy of x before the final recomputation.
    xs: &'s mut [T],
    u: &'s mut [T],
    /// Jᵀ f, kept up to date through the rotations of J once computed in a solve.
    wf: &'s mut [T],
    /// Whether `wf` is Jᵀ f for the current J.
    wf_valid: bool,
    bs: &'s mut [T],
    /// Per row of W: slack v − wᵀx when last computed, the path length `acc` then, and ‖w‖.
    sl: &'s mut [T],
    at: &'s mut [T],
    wn: &'s mut [T],
    /// Length of the path x travelled (Σ|t|·‖z‖) since the slacks were all computed.
    acc: T,
    /// Whether `sl`/`at` hold values for every (unscreened) row in this solve.
    rows_valid: bool,
    /// Header (see [`HDR`]), the active set, scratch, and per-constraint flags.
    iw: &'s mut [usize],
    q: usize,
    iters: u32,
    /// The deadline check of [`DenseSolver::until`].
    stop: Option<&'s mut (dyn FnMut() -> bool + 'a)>,
}

const NONE: usize = 0;
const ACTIVE: usize = 1;
/// Equality found linearly dependent on the others: checked for consistency instead.
const DEPENDENT: usize = 2;

impl<'s, 'a, T: Real> Gi<'s, 'a, T> {
    fn new(
        qp: &'s DenseQp<'a, T>,
        st: &'s QpStep<'s, T>,
        work: &'s mut [T],
        iw: &'s mut [usize],
        set: &'s QpSettings<T>,
    ) -> Self {
        let n = qp.dims.n;
        let (jt, rest) = work.split_at_mut(n * n);
        let (r, rest) = rest.split_at_mut(n * n);
        let (d, rest) = rest.split_at_mut(n);
        let (zd, rest) = rest.split_at_mut(n);
        let (rv, rest) = rest.split_at_mut(n);
        let (xs, rest) = rest.split_at_mut(n);
        let (u, rest) = rest.split_at_mut(n + 1);
        let (wf, rest) = rest.split_at_mut(n);
        let (bs, rest) = rest.split_at_mut(n + 8);
        let m = qp.dims.m_in;
        let (sl, rest) = rest.split_at_mut(m);
        let (at, rest) = rest.split_at_mut(m);
        let (wn, _) = rest.split_at_mut(m);
        if iw[3] != NORMS_VALID {
            for (i, w) in wn.iter_mut().enumerate() {
                let row = &qp.w[i * n..(i + 1) * n];
                *w = dot(row, row).sqrt();
            }
            iw[3] = NORMS_VALID;
        }
        Self {
            qp,
            st,
            set,
            n,
            jt,
            r,
            d,
            zd,
            rv,
            xs,
            u,
            wf,
            wf_valid: false,
            bs,
            sl,
            at,
            wn,
            acc: T::zero(),
            rows_valid: false,
            iw,
            q: 0,
            iters: 0,
            stop: None,
        }
    }

    fn n_ids(&self) -> usize {
        self.qp.dims.m_eq + self.qp.dims.n_ineq_total()
    }

    fn kind(&self, id: usize) -> Kind {
        let d = &self.qp.dims;
        if id < d.m_eq {
            Kind::Eq(id)
        } else if id < d.m_eq + d.m_in {
            Kind::Row(id - d.m_eq)
        } else if id < d.m_eq + d.m_in + d.n {
            Kind::Lower(id - d.m_eq - d.m_in)
        } else {
            Kind::Upper(id - d.m_eq - d.m_in - d.n)
        }
    }

    /// Right-hand side b of the ≥ form, or None when the constraint is absent (infinite bound).
    fn rhs(&self, id: usize) -> Option<T> {
        match self.kind(id) {
            Kind::Eq(i) => Some(self.st.q[i]),
            Kind::Row(i) => {
                let v = self.st.v[i];
                if no_upper(v) { None } else { Some(-v) }
            }
            Kind::Lower(j) => {
                let b = self.st.lb[j];
                if no_lower(b) { None } else { Some(b) }
            }
            Kind::Upper(j) => {
                let b = self.st.ub[j];
                if no_upper(b) { None } else { Some(-b) }
            }
        }
    }

    /// nᵀx for constraint `id`.
    fn ndot(&self, id: usize, x: &[T]) -> T {
        let n = self.n;
        match self.kind(id) {
            Kind::Eq(i) => dot(&self.qp.g[i * n..(i + 1) * n], x),
            Kind::Row(i) => -dot(&self.qp.w[i * n..(i + 1) * n], x),
            Kind::Lower(j) => x[j],
            Kind::Upper(j) => -x[j],
        }
    }

    /// d = Jᵀ n for constraint `id`; returns |d|².
    fn compute_d(&mut self, id: usize) -> T {
        let n = self.n;
        match self.kind(id) {
            Kind::Eq(i) | Kind::Row(i) => {
                let (row, sign) = match self.kind(id) {
                    Kind::Eq(_) => (&self.qp.g[i * n..(i + 1) * n], T::one()),
                    _ => (&self.qp.w[i * n..(i + 1) * n], -T::one()),
                };
                for k in 0..n {
                    self.d[k] = sign * dot(&self.jt[k * n..(k + 1) * n], row);
                }
            }
            Kind::Lower(j) => {
                for k in 0..n {
                    self.d[k] = self.jt[k * n + j];
                }
            }
            Kind::Upper(j) => {
                for k in 0..n {
                    self.d[k] = -self.jt[k * n + j];
                }
            }
        }
        dot(self.d, self.d)
    }

    /// |d₂|² where d₂ = d[q..n] (the part outside the active span).
    fn d2_norm2(&self) -> T {
        dot(&self.d[self.q..], &self.d[self.q..])
    }

    /// zd = J₂ d₂ (primal step direction).
    fn compute_z(&mut self) {
        let n = self.n;
        for x in self.zd.iter_mut() {
            *x = T::zero();
        }
        for k in self.q..n {
            let dk = self.d[k];
            if dk != T::zero() {
                axpy(dk, &self.jt[k * n..(k + 1) * n], self.zd);
            }
        }
    }

    /// rv = R⁻¹ d₁ (dual step direction of the active constraints).
    fn compute_r(&mut self) {
        let n = self.n;
        for i in (0..self.q).rev() {
            let mut s = self.d[i];
            for j in i + 1..self.q {
                s -= self.r[i * n + j] * self.rv[j];
            }
            self.rv[i] = s / self.r[i * n + i];
        }
    }

    /// Appends constraint `id` (with d = Jᵀn computed) to the active set: Givens rotations zero
    /// d[q+1..n] into d[q], applied to the columns of J; d[0..=q] becomes R's new column.
    fn add(&mut self, id: usize, u_new: T) {
        let n = self.n;
        let q = self.q;
        for j in (q + 1..n).rev() {
            let (a, b) = (self.d[j - 1], self.d[j]);
            if b == T::zero() {
                continue;
            }
            let h = givens_norm(a, b);
            let (c, s) = (a / h, b / h);
            self.d[j - 1] = h;
            self.d[j] = T::zero();
            let (lo, hi) = self.jt.split_at_mut(j * n);
            rotate(&mut lo[(j - 1) * n..], &mut hi[..n], c, s);
            if self.wf_valid {
                let (a, b) = (self.wf[j - 1], self.wf[j]);
                self.wf[j - 1] = c * a + s * b;
                self.wf[j] = c * b - s * a;
            }
        }
        for i in 0..=q {
            self.r[i * n + q] = self.d[i];
        }
        self.u[q] = u_new;
        let cur = HDR;
        self.iw[cur + q] = id;
        let flags = HDR + 2 * n;
        self.iw[flags + id] = ACTIVE;
        self.q += 1;
    }

    /// Removes the active constraint at position k: deletes R's column k and restores the
    /// triangle with Givens rotations on rows, applied to the columns of J.
    fn drop_at(&mut self, k: usize) {
        let n = self.n;
        let q = self.q;
        let cur = HDR;
        let flags = HDR + 2 * n;
        let id = self.iw[cur + k];
        self.iw[flags + id] = NONE;
        // The row's cached slack is from before it became active (or from an earlier solve):
        // x has moved along it since, so it certifies nothing; the next scan evaluates it.
        if let Kind::Row(i) = self.kind(id) {
            self.sl[i] = T::neg_infinity();
        }
        for j in k + 1..q {
            for i in 0..=j {
                self.r[i * n + j - 1] = self.r[i * n + j];
            }
            self.iw[cur + j - 1] = self.iw[cur + j];
            self.u[j - 1] = self.u[j];
        }
        for j in k..q - 1 {
            let (a, b) = (self.r[j * n + j], self.r[(j + 1) * n + j]);
            if b == T::zero() {
                continue;
            }
            let h = givens_norm(a, b);
            let (c, s) = (a / h, b / h);
            self.r[j * n + j] = h;
            self.r[(j + 1) * n + j] = T::zero();
            {
                let (lo, hi) = self.r.split_at_mut((j + 1) * n);
                rotate(
                    &mut lo[j * n + j + 1..j * n + q - 1],
                    &mut hi[j + 1..q - 1],
                    c,
                    s,
                );
            }
            let (lo, hi) = self.jt.split_at_mut((j + 1) * n);
            rotate(&mut lo[j * n..], &mut hi[..n], c, s);
            if self.wf_valid {
                let (a, b) = (self.wf[j], self.wf[j + 1]);
                self.wf[j] = c * a + s * b;
                self.wf[j + 1] = c * b - s * a;
            }
        }
        self.q -= 1;
        self.iters += 1;
    }

    /// The optimum on the current active set (all active constraints as equalities) and its
    /// multipliers: x = J₁R⁻ᵀb_A − J₂J₂ᵀF, u = R⁻¹(R⁻ᵀb_A + J₁ᵀF).
    fn solve_on_active(&mut self, x: &mut [T]) {
        let n = self.n;
        let q = self.q;
        // Jᵀ f once per solve (and after a rebuild); the rotations of J keep it up to date.
        if !self.wf_valid {
            for k in 0..n {
                self.wf[k] = dot(&self.jt[k * n..(k + 1) * n], self.st.f);
            }
            self.wf_valid = true;
        }
        let cur = HDR;
        for i in 0..q {
            let id = self.iw[cur + i];
            let b = self.rhs(id).unwrap_or(T::zero());
            let mut s = b;
            for j in 0..i {
                s -= self.r[j * n + i] * self.bs[j];
            }
            self.bs[i] = s / self.r[i * n + i];
        }
        for x in x.iter_mut() {
            *x = T::zero();
        }
        for k in 0..n {
            let yk = if k < q { self.bs[k] } else { -self.wf[k] };
            if yk != T::zero() {
                axpy(yk, &self.jt[k * n..(k + 1) * n], x);
            }
        }
        for i in 0..q {
            self.d[i] = self.bs[i] + self.wf[i];
        }
        self.compute_r();
        self.u[..q].copy_from_slice(&self.rv[..q]);
        self.rows_valid = false;
    }

    /// The most violated inactive inequality at x: (id, slack < 0), or None when feasible.
    /// `wx`, when given, is W x (precomputed by the caller for the unconstrained optimum). Rows
    /// of W whose last slack minus ‖w‖·(path length since) is still feasible are skipped: they
    /// cannot be violated (|wᵀΔx| ≤ ‖w‖‖Δx‖).
    #[allow(clippy::needless_range_loop)] // j indexes x, both bounds and two flags
    fn most_violated(&mut self, x: &[T], wx: Option<&[T]>) -> Option<(usize, T)> {
        let d = self.qp.dims;
        let n = self.n;
        let flags = HDR + 2 * n;
        let tol = self.set.tol_feas;
        let mut best_id = usize::MAX;
        let mut best_s = T::infinity();
        let screen = self.rows_valid && wx.is_none();
        let (m, acc, w) = (d.m_in, self.acc, self.qp.w);
        let rows = self.st.v[..m]
            .iter()
            .zip(&self.iw[flags + d.m_eq..flags + d.m_eq + m])
            .zip(self.sl[..m].iter_mut())
            .zip(self.at[..m].iter_mut())
            .zip(&self.wn[..m]);
        for (i, ((((v, flag), sl), at), wn)) in rows.enumerate() {
            let v = *v;
            if *flag != NONE || no_upper(v) {
                continue;
            }
            let thr = -tol * (T::one() + v.abs());
            if screen && *sl - *wn * (acc - *at) >= thr {
                continue;
            }
            let wxi = match wx {
                Some(wx) => wx[i],
                None => dot(&w[i * n..(i + 1) * n], x),
            };
            let s = v - wxi;
            *sl = s;
            *at = acc;
            if s < thr || s.is_nan() {
                let id = d.m_eq + i;
                if s.is_nan() {
                    return Some((id, s));
                }
                if s < best_s {
                    best_s = s;
                    best_id = id;
                }
            }
        }
        self.rows_valid = true;
        if d.bounds {
            let lo = d.m_eq + d.m_in;
            for j in 0..n {
                let (l, u) = (self.st.lb[j], self.st.ub[j]);
                if self.iw[flags + lo + j] == NONE && !no_lower(l) {
                    let s = x[j] - l;
                    if s < -tol * (T::one() + l.abs()) || s.is_nan() {
                        if s.is_nan() {
                            return Some((lo + j, s));
                        }
                        if s < best_s {
                            best_s = s;
                            best_id = lo + j;
                        }
                    }
                }
                if self.iw[flags + lo + n + j] == NONE && !no_upper(u) {
                    let s = u - x[j];
                    if s < -tol * (T::one() + u.abs()) || s.is_nan() {
                        if s.is_nan() {
                            return Some((lo + n + j, s));
                        }
                        if s < best_s {
                            best_s = s;
                            best_id = lo + n + j;
                        }
                    }
                }
            }
        }
        (best_id != usize::MAX).then_some((best_id, best_s))
    }

    /// The iteration limit, then the caller's deadline.
    fn limit(&mut self) -> Option<QpStatus> {
        if self.iters >= self.set.max_iter {
            return Some(QpStatus::MaxIterations);
        }
        let stopped = self.stop.as_mut().is_some_and(|stop| stop());
        stopped.then_some(QpStatus::TimeLimit)
    }

    fn finish(&mut self, status: QpStatus, x: &mut [T]) -> QpInfo {
        let status = if status == QpStatus::Solved && x.iter().any(|v| !v.is_finite()) {
            QpStatus::NumericalError
        } else {
            status
        };
        // An active simple bound holds to rounding; put the variable exactly on it (a
        // saturated input is then exactly its limit).
        let d = self.qp.dims;
        if status == QpStatus::Solved && d.bounds {
            let (n, lo) = (self.n, d.m_eq + d.m_in);
            for k in 0..self.q {
                let id = self.iw[HDR + k];
                if (lo..lo + n).contains(&id) {
                    x[id - lo] = self.st.lb[id - lo];
                } else if (lo + n..lo + 2 * n).contains(&id) {
                    x[id - lo - n] = self.st.ub[id - lo - n];
                }
            }
        }
        // Keep the active set (equalities first) with J and R for the next solve's warm start,
        // and for `active_set`/`multipliers` (aligned with `u`).
        // A solve stopped by a limit keeps its (consistent) active set and factor too: the
        // next solve continues from it instead of from scratch.
        let q = self.q;
        let limited = matches!(status, QpStatus::MaxIterations | QpStatus::TimeLimit);
        if status == QpStatus::Solved || limited {
            self.iw[0] = q;
            self.iw[1] = if q > 0 { FACTOR_VALID } else { 0 };
        } else {
            self.iw[0] = 0;
            self.iw[1] = 0;
        }
        QpInfo::new(status, self.iters, q)
    }

    /// Adds equalities and then the constraints listed in `tmp[..count]` to an empty active set
    /// with J = L⁻ᵀ, skipping dependent ones (dependent equalities are flagged for a
    /// consistency check).
    fn rebuild(&mut self, count: usize) {
        let n = self.n;
        let dims = self.qp.dims;
        let m_eq = dims.m_eq;
        let flags = HDR + 2 * n;
        let n_ids = self.n_ids();
        for f in &mut self.iw[flags..flags + n_ids] {
            *f = NONE;
        }
        self.jt.copy_from_slice(self.qp.linv);
        self.wf_valid = false;
        self.q = 0;
        self.iw[2] = 0;
        let dep2 = self.set.tol_dep * self.set.tol_dep;
        for id in 0..m_eq {
            let dd = self.compute_d(id);
            if self.d2_norm2() <= dep2 * dd || dd == T::zero() {
                self.iw[flags + id] = DEPENDENT;
            } else {
                self.add(id, T::zero());
            }
        }
        for i in 0..count {
            let id = self.iw[HDR + n + i];
            if id < m_eq || id >= n_ids || self.iw[flags + id] != NONE || self.rhs(id).is_none() {
                continue;
            }
            // Never both sides of one bound.
            let other = match self.kind(id) {
                Kind::Lower(j) => Some(m_eq + dims.m_in + n + j),
                Kind::Upper(j) => Some(m_eq + dims.m_in + j),
                _ => None,
            };
            if other.is_some_and(|o| self.iw[flags + o] != NONE) {
                continue;
            }
            if self.q >= n {
                break;
            }
            let dd = self.compute_d(id);
            if self.d2_norm2() <= dep2 * dd || dd == T::zero() {
                continue;
            }
            self.add(id, T::zero());
        }
    }

    fn run(&mut self, z_unc: Option<&[T]>, wz_unc: Option<&[T]>, x: &mut [T]) -> QpInfo {
        match self.start(z_unc, wz_unc, x) {
            Ok(()) => self.main_loop(x),
            Err(info) => info,
        }
    }

    /// Steps 1 and 2 of [`Self::run`]: the unconstrained optimum when it is feasible, otherwise
    /// the starting active set, made dual feasible. `Err` carries a finished answer.
    fn start(
        &mut self,
        z_unc: Option<&[T]>,
        wz_unc: Option<&[T]>,
        x: &mut [T],
    ) -> Result<(), QpInfo> {
        let n = self.n;
        let m_eq = self.qp.dims.m_eq;
        let flags = HDR + 2 * n;
        // Crossing bounds are infeasible whatever the method does.
        if self
            .st
            .lb
            .iter()
            .zip(self.st.ub)
            .fold(false, |b, (l, u)| b | (l > u))
        {
            self.q = 0;
            return Err(self.finish(QpStatus::PrimalInfeasible, x));
        }
        let warm_count = if self.set.warm_start {
            self.iw[0].min(n)
        } else {
            0
        };
        let reuse = warm_count > 0 && self.iw[1] == FACTOR_VALID && self.iw[2] < REFRESH_EVERY;
        if !reuse {
            let n_ids = self.n_ids();
            for f in &mut self.iw[flags..flags + n_ids] {
                *f = NONE;
            }
        }

        // 1. With no previous active set: the unconstrained optimum, the answer if feasible
        //    (the common MPC case).
        let mut have_unc = false;
        if warm_count == 0 && m_eq == 0 {
            match z_unc {
                Some(zu) => x.copy_from_slice(zu),
                None => {
                    let _ = self.qp.unconstrained(self.st.f, x);
                }
            }
            have_unc = true;
            if self.most_violated(x, wz_unc).is_none() {
                self.q = 0;
                return Err(self.finish(QpStatus::Solved, x));
            }
        }

        // 2. The starting active set: the previous one with its J and R when valid, otherwise
        //    built from J = L⁻ᵀ (equalities, then the previous inequalities).
        if reuse {
            self.q = warm_count;
            self.iw[2] += 1;
            // Constraints whose right-hand side became "none" leave the set.
            let mut i = 0;
            while i < self.q {
                if self.rhs(self.iw[HDR + i]).is_none() {
                    self.drop_at(i);
                } else {
                    i += 1;
                }
            }
        } else {
            let (cur, tmp) = self.iw[HDR..HDR + 2 * n].split_at_mut(n);
            tmp[..warm_count].copy_from_slice(&cur[..warm_count]);
            self.rebuild(warm_count);
        }
        if self.q > 0 || !have_unc {
            self.solve_on_active(x);
        }
        // Drop inequalities with negative multipliers until dual feasible (the warm start
        // guessed wrong), so x is the optimum on its active set with u ≥ 0.
        loop {
            let mut worst: Option<(usize, T)> = None;
            for i in 0..self.q {
                let id = self.iw[HDR + i];
                if id >= m_eq && self.u[i] < T::zero() && worst.is_none_or(|(_, w)| self.u[i] < w) {
                    worst = Some((i, self.u[i]));
                }
            }
            let Some((k, _)) = worst else { break };
            if let Some(limit) = self.limit() {
                return Err(self.finish(limit, x));
            }
            self.drop_at(k);
            self.solve_on_active(x);
        }
        // Dependent equalities must hold at x (they are combinations of the independent ones).
        for id in 0..m_eq {
            if self.iw[flags + id] == DEPENDENT {
                let b = self.st.q[id];
                let s = self.ndot(id, x) - b;
                if s.abs() > self.set.tol_feas * (T::one() + b.abs()) * T::lit(100.0) {
                    return Err(self.finish(QpStatus::PrimalInfeasible, x));
                }
            }
        }
        Ok(())
    }

    /// Step 3 of [`Self::run`]: add the most violated constraint (Goldfarb–Idnani) until none is.
    fn main_loop(&mut self, x: &mut [T]) -> QpInfo {
        let m_eq = self.qp.dims.m_eq;
        // 3. Main loop: add the most violated constraint (Goldfarb–Idnani).
        let dep2 = self.set.tol_dep * self.set.tol_dep;
        let mut changed = false;
        loop {
            let Some((p, mut s)) = self.most_violated(x, None) else {
                if changed {
                    // Recompute x from the final active set (removes the rounding accumulated
                    // by the steps); rescan only if that moved x noticeably.
                    changed = false;
                    self.xs.copy_from_slice(x);
                    self.solve_on_active(x);
                    let moved = x.iter().zip(self.xs.iter()).any(|(a, b)| {
                        (*a - *b).abs() > T::lit(1e3) * T::epsilon() * (T::one() + a.abs())
                    });
                    if moved {
                        continue;
                    }
                }
                return self.finish(QpStatus::Solved, x);
            };
            if s.is_nan() {
                return self.finish(QpStatus::NumericalError, x);
            }
            changed = true;
            let mut u_p = T::zero();
            loop {
                if let Some(limit) = self.limit() {
                    return self.finish(limit, x);
                }
                // Step directions: primal z = J₂d₂, dual r = R⁻¹d₁, with d = Jᵀn_p.
                let dd = self.compute_d(p);
                let d2 = self.d2_norm2();
                let primal_ok = d2 > dep2 * dd && d2 > T::zero();
                if primal_ok {
                    self.compute_z();
                }
                self.compute_r();
                // Partial (dual) step length: the first active inequality whose multiplier
                // reaches 0.
                let mut t1 = T::infinity();
                let mut k_drop = usize::MAX;
                for i in 0..self.q {
                    let id = self.iw[HDR + i];
                    if id >= m_eq && self.rv[i] > T::zero() {
                        let t = self.u[i] / self.rv[i];
                        if t < t1 {
                            t1 = t;
                            k_drop = i;
                        }
                    }
                }
                // Full (primal) step length: p becomes tight.
                let t2 = if primal_ok {
                    (-s / d2).max(T::zero())
                } else {
                    T::infinity()
                };
                if t1 == T::infinity() && t2 == T::infinity() {
                    // Neither a primal nor a dual step exists: the constraints are inconsistent.
                    return self.finish(QpStatus::PrimalInfeasible, x);
                }
                let t = t1.min(t2);
                if !t.is_finite() {
                    return self.finish(QpStatus::NumericalError, x);
                }
                if primal_ok {
                    axpy(t, self.zd, x);
                    self.acc += t.abs() * dot(self.zd, self.zd).sqrt();
                }
                for i in 0..self.q {
                    self.u[i] -= t * self.rv[i];
                }
                u_p += t;
                if primal_ok && t2 <= t1 {
                    self.add(p, u_p);
                    self.iters += 1;
                    break;
                }
                // Partial step: drop the blocking constraint, retry p from the new point.
                self.u[k_drop] = T::zero();
                self.drop_at(k_drop);
                let b = self.rhs(p).unwrap_or(T::zero());
                s = self.ndot(p, x) - b;
            }
        }
    }
}

/// √(a² + b²) for a Givens rotation: the plain formula where a² + b² is finite and normal
/// (the common case, a few cycles), `hypot` (no overflow or underflow, but a libm call) else.
#[inline]
fn givens_norm<T: Real>(a: T, b: T) -> T {
    let s = a * a + b * b;
    if s.is_finite() && s >= T::min_positive_value() {
        s.sqrt()
    } else {
        a.hypot(b)
    }
}

/// Applies the plane rotation [c s; −s c] to the pair (a, b), elementwise.
#[inline]
fn rotate<T: Real>(a: &mut [T], b: &mut [T], c: T, s: T) {
    for (x, y) in a.iter_mut().zip(b.iter_mut()) {
        let (xa, yb) = (*x, *y);
        *x = c * xa + s * yb;
        *y = c * yb - s * xa;
    }
}
