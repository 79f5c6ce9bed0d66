//! The step of an MPC on the exactly linear normal form (2.171) (`#[normal_form_mpc]`).
//!
//! The prediction model is, per output, the chain of r_i integrators y_i^(r_i) = v_i, discretised
//! exactly under a held v: z(k+1) = A z(k) + B v(k) with no linearisation error anywhere. Its
//! condensed matrices S_x, S_u, the Hessian H, its inverse factor L⁻¹, F_e and K_e = −H⁻¹F_e are
//! fixed data (compile-time tables). With the reference z_r(k) extrapolated by the same chain
//! under a held v_r, the cost Σ(z − z_r)ᵀQ(z − z_r) + (v − v_r)ᵀR(v − v_r) (+ terminal P) is
//! ½VᵀHV + FᵀV with F = F_e e0 − H(1 ⊗ v_r), e0 = z(0) − z_r(0), and its unconstrained optimum
//! is V = 1 ⊗ v_r + K_e e0.
//!
//! The physical limits u_min ≤ u ≤ u_max with u = A(x)⁻¹(v − b(x)) become, at stage k with the
//! state estimate x_k, the rows  M_k v_k ≤ u_max + M_k b_k  and  −M_k v_k ≤ −u_min − M_k b_k,
//! M_k = A(x_k)⁻¹ (for m = 1 the interval of v_k between b_k + u_min/M_k and b_k + u_max/M_k,
//! passed to the solver as simple bounds): exact at stage 0 (x_0 is the measurement), an approximation later (the caller
//! chooses x_k: frozen at x_0, or along the previous predicted trajectory). Only these rows of
//! W change from step to step; H and its factor stay the compile-time constants. Output bounds
//! are exact (linear in z) and constant rows. Everything runs on caller-provided slices: no heap.

use crate::Real;
use crate::feedback::FeedbackError;
use crate::linalg::dot;
use crate::qp::dense::{DenseQp, DenseSolver};
use crate::qp::{QpDims, QpError, QpInfo, QpSettings, QpStep};

/// How the input limits of stages 1..N−1 are evaluated (stage 0 is always exact at x(0)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LaterStages {
    /// A(x), b(x) frozen at the measured x(0).
    Frozen,
    /// A(x), b(x) at the states of the previous step's predicted trajectory (x recovered from
    /// z by Newton on Φ; a stage where that fails falls back to x(0)).
    Predicted,
}

/// What a step of a normal-form controller returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NfStep<T, const NU: usize> {
    /// The input to apply now, u = A(x)⁻¹(v0 − b(x)), always within [u_min, u_max].
    pub u: [T; NU],
    /// The virtual input v0 it realises.
    pub v: [T; NU],
    /// Solved, or why not (then `u` is the unconstrained optimum's input clamped to the limits).
    pub status: super::MpcStatus,
    /// QP iterations.
    pub iterations: u32,
}

/// Faults of a normal-form step, reported before anything is applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NfMpcError {
    /// The law's faults at x(0): non-finite state, parameter or result, singular A(x(0)).
    Feedback(FeedbackError),
    /// A reference entry is not finite (its index, row-major).
    NonFiniteReference(usize),
    /// Misuse of the QP interface (a bug in the generated code).
    Qp(QpError),
}

impl core::fmt::Display for NfMpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            NfMpcError::Feedback(e) => write!(f, "{e}"),
            NfMpcError::NonFiniteReference(i) => write!(f, "reference entry {i} is not finite"),
            NfMpcError::Qp(e) => write!(f, "QP interface misuse: {e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for NfMpcError {}

impl From<FeedbackError> for NfMpcError {
    fn from(e: FeedbackError) -> Self {
        NfMpcError::Feedback(e)
    }
}

impl From<QpError> for NfMpcError {
    fn from(e: QpError) -> Self {
        NfMpcError::Qp(e)
    }
}

/// The controller status of a QP outcome.
pub fn status_of(s: crate::qp::QpStatus) -> super::MpcStatus {
    use crate::qp::QpStatus;
    match s {
        QpStatus::Solved => super::MpcStatus::Solved,
        QpStatus::PrimalInfeasible => super::MpcStatus::Infeasible,
        QpStatus::MaxIterations => super::MpcStatus::MaxIterations,
        QpStatus::TimeLimit => super::MpcStatus::TimeLimit,
        QpStatus::NonFiniteData | QpStatus::NumericalError => super::MpcStatus::NumericalError,
    }
}

/// The fixed data of a normal-form MPC (row-major, sizes in the field docs; nv = N·m).
#[derive(Debug, Clone, Copy)]
pub struct NfTables<'a, T> {
    /// Σ r_i, the size of z.
    pub nz: usize,
    /// Number of inputs m (= outputs = virtual inputs).
    pub m: usize,
    /// Horizon N.
    pub horizon: usize,
    /// L⁻¹ with H = LLᵀ, nd × nd (nd = nv + ns: V, then the slacks).
    pub linv: &'a [T],
    /// F_e (nd × nz): F = F_e e0 − H_v v_r (+ ρ on the slacks).
    pub f_e: &'a [T],
    /// H_v = H (1 ⊗ I_m; 0) (nd × m).
    pub h_v: &'a [T],
    /// K_e = −H⁻¹F_e (nd × nz).
    pub k_e: &'a [T],
    /// S_x = [A; …; A^N] (N·nz × nz).
    pub sx: &'a [T],
    /// S_u (N·nz × nv), block lower triangular.
    pub su: &'a [T],
    /// Output-bound rows: the index (stage·nz + position of y_i in z) of each row's z entry.
    pub out_index: &'a [usize],
    /// Output-bound rows: +1 for an upper bound, −1 for a lower bound.
    pub out_sign: &'a [T],
    /// Output-bound rows: s·bound (row s·z ≤ s·bound).
    pub out_bound: &'a [T],
    /// Number of slacks ns of soft output bounds (0: hard bounds).
    pub ns: usize,
    /// Output-bound rows: the slack relaxing each row (empty when ns = 0).
    pub out_slack: &'a [usize],
    /// Soft output bounds: the linear penalty ρ and the slack weight w (unused when ns = 0).
    pub soft: [T; 2],
    /// Input lower bounds (m; ≤ −1e30: none).
    pub u_min: &'a [T],
    /// Input upper bounds (m; ≥ 1e30: none).
    pub u_max: &'a [T],
    /// Tolerance on the decoupling matrix (as the law's `SINGULAR_TOLERANCE`).
    pub singular_tolerance: f64,
    /// The input limits as simple bounds on v (only for m = 1, where M_k is a scalar and the
    /// two rows of stage k are the interval between b_k + u_min/M_k and b_k + u_max/M_k): no
    /// input rows in W, which then does not change from step to step.
    pub input_bounds: bool,
    /// QP settings.
    pub settings: QpSettings<T>,
}

impl<T: Real> NfTables<'_, T> {
    /// nv = N·m, the number of decision variables.
    pub const fn nv(&self) -> usize {
        self.horizon * self.m
    }
    /// nd = nv + ns, the QP's variables (V, then the slacks of soft output bounds).
    pub const fn nd(&self) -> usize {
        self.nv() + self.ns
    }
    /// Number of input rows of W: 2m per stage, none with [`NfTables::input_bounds`].
    pub fn input_rows(&self) -> usize {
        if self.input_bounds { 0 } else { 2 * self.nv() }
    }
    /// Number of inequality rows: the input rows, the output rows, then ε ≥ 0 for each slack.
    pub fn m_in(&self) -> usize {
        self.input_rows() + self.out_index.len() + self.ns
    }
    /// The QP's dimensions (with simple bounds when the input limits are bounds).
    pub fn dims(&self) -> QpDims {
        let d = QpDims::new(self.nd()).with_ineq(self.m_in());
        if self.input_bounds {
            d.with_bounds()
        } else {
            d
        }
    }
}

/// The mutable arrays of a normal-form controller.
#[derive(Debug)]
pub struct NfState<'a, T> {
    /// W (m_in × nv); the output rows are written by [`init_rows`], the input rows per step.
    pub w: &'a mut [T],
    /// Right-hand side (m_in).
    pub v: &'a mut [T],
    /// W z_unc (m_in).
    pub wz: &'a mut [T],
    /// Linear term F (nv).
    pub f: &'a mut [T],
    /// Unconstrained optimum (nv).
    pub z_unc: &'a mut [T],
    /// Solution V (nv).
    pub z: &'a mut [T],
    /// Lower and upper bounds on V and the slacks (nd each; used with
    /// [`NfTables::input_bounds`], else untouched).
    pub lb: &'a mut [T],
    /// See `lb`.
    pub ub: &'a mut [T],
    /// Dense solver workspace.
    pub work: &'a mut [T],
    /// Dense solver integer workspace.
    pub iwork: &'a mut [usize],
}

/// Writes the constant rows of W (m_in × nd): output row r0 + i (r0 = the input rows) is
/// s_i · (row out_index_i of S_u), minus its slack when soft; then −ε_s ≤ 0 per slack.
pub fn init_rows<T: Real>(t: &NfTables<'_, T>, w: &mut [T]) {
    let (nv, nd, r0) = (t.nv(), t.nd(), t.input_rows());
    for v in w.iter_mut() {
        *v = T::zero();
    }
    for (i, (&idx, &s)) in t.out_index.iter().zip(t.out_sign).enumerate() {
        let r = r0 + i;
        let row = &mut w[r * nd..(r + 1) * nd];
        for (dst, src) in row.iter_mut().zip(&t.su[idx * nv..(idx + 1) * nv]) {
            *dst = s * *src;
        }
        if let Some(&c) = t.out_slack.get(i).filter(|_| t.ns > 0) {
            row[nv + c] = -T::one();
        }
    }
    for c in 0..t.ns {
        let r = r0 + t.out_index.len() + c;
        w[r * nd + nv + c] = -T::one();
    }
}

/// M = A⁻¹ of an m×m decoupling matrix `a` (row-major), with the law's singularity rule
/// ([`solve_decoupling`](crate::feedback::solve_decoupling) with no term magnitudes): the rows of A are scaled by their norms
/// ‖A_i‖₂, and A is refused when the determinant ρ of the scaled matrix has |ρ| < `tolerance`.
/// One factorisation with the m columns of the scaled identity as right-hand sides (the same
/// operations, column by column, as m calls of `solve_decoupling`, so the same numbers);
/// `col` is scratch of at least m² entries.
pub fn invert_decoupling<T: Real>(
    a: &[T],
    m: usize,
    inv: &mut [T],
    col: &mut [T],
    tolerance: f64,
) -> Result<(), FeedbackError> {
    let mm = m * m;
    if a.len() < mm || inv.len() < mm || col.len() < mm || a[..mm].iter().any(|v| !v.is_finite()) {
        return Err(FeedbackError::NonFiniteResult);
    }
    if m == 2 {
        return invert_2x2(a, inv, tolerance);
    }
    let scaled = &mut col[..mm];
    scaled.copy_from_slice(&a[..mm]);
    for e in inv[..mm].iter_mut() {
        *e = T::zero();
    }
    for i in 0..m {
        let norm = row_norm(&a[i * m..(i + 1) * m]);
        if norm == T::zero() {
            return Err(FeedbackError::SingularDecoupling {
                det: 0.0,
                ratio: 0.0,
                tolerance,
            });
        }
        for e in scaled[i * m..(i + 1) * m].iter_mut() {
            *e /= norm;
        }
        inv[i * m + i] = T::one() / norm;
    }
    let ratio = match crate::linalg::solve_in_place(scaled, m, &mut inv[..mm], m) {
        Ok(det) => det.to_f64_lossless(),
        Err(crate::linalg::LinalgError::Singular) => 0.0,
        Err(_) => return Err(FeedbackError::NonFiniteResult),
    };
    // A NaN ratio compares false: refused too.
    let accepted = ratio.abs() >= tolerance;
    if !accepted {
        // Π‖A_i‖ only for the report of the refusal (as the law's det).
        let log_scale: f64 = (0..m)
            .map(|i| num_traits::Float::ln(row_norm(&a[i * m..(i + 1) * m]).to_f64_lossless()))
            .sum();
        return Err(FeedbackError::SingularDecoupling {
            det: ratio * num_traits::Float::exp(log_scale),
            ratio,
            tolerance,
        });
    }
    Ok(())
}

/// [`invert_decoupling`] for m = 2 in closed form: ρ = det A / (‖A_0‖‖A_1‖), and A⁻¹ the
/// adjugate over det A (the same rule; the numbers differ from the factorisation's only by
/// rounding).
fn invert_2x2<T: Real>(a: &[T], inv: &mut [T], tolerance: f64) -> Result<(), FeedbackError> {
    // Divisions and square roots dominate this (it runs once per stage). In f64, with row
    // norms where nothing below can overflow or underflow, the rule |ρ| ≥ tol is tested as
    // det² ≥ tol²‖A_0‖²‖A_1‖² (no square root, no division) and A⁻¹ costs one division; a
    // refusal (or any other data) takes the scaled path, which also reports ρ.
    if T::epsilon() < T::lit(1e-10) {
        let n0s = a[0] * a[0] + a[1] * a[1];
        let n1s = a[2] * a[2] + a[3] * a[3];
        let (lo, hi) = (T::lit(1e-120), T::lit(1e120));
        let det = a[0] * a[3] - a[1] * a[2];
        if n0s >= lo
            && n0s <= hi
            && n1s >= lo
            && n1s <= hi
            && det * det >= T::lit(tolerance * tolerance) * (n0s * n1s)
        {
            let q = T::one() / det;
            inv[0] = a[3] * q;
            inv[1] = -a[1] * q;
            inv[2] = -a[2] * q;
            inv[3] = a[0] * q;
            if inv[..4].iter().all(|v| v.is_finite()) {
                return Ok(());
            }
        }
    }
    let ((n0, r0), (n1, r1)) = (norm_and_inverse(a[0], a[1]), norm_and_inverse(a[2], a[3]));
    if n0 == T::zero() || n1 == T::zero() {
        return Err(FeedbackError::SingularDecoupling {
            det: 0.0,
            ratio: 0.0,
            tolerance,
        });
    }
    // The determinant of the row-scaled matrix (scaled first: no overflow of det A itself).
    let (s00, s01, s10, s11) = (a[0] * r0, a[1] * r0, a[2] * r1, a[3] * r1);
    let rho = s00 * s11 - s01 * s10;
    let ratio = rho.to_f64_lossless();
    let accepted = ratio.abs() >= tolerance;
    if !accepted {
        return Err(FeedbackError::SingularDecoupling {
            det: ratio * n0.to_f64_lossless() * n1.to_f64_lossless(),
            ratio,
            tolerance,
        });
    }
    // A⁻¹ = S⁻¹ D⁻¹ with S = D⁻¹A, D = diag(n0, n1).
    let q = T::one() / rho;
    inv[0] = s11 * q * r0;
    inv[1] = -s01 * q * r1;
    inv[2] = -s10 * q * r0;
    inv[3] = s00 * q * r1;
    if inv[..4].iter().any(|v| !v.is_finite()) {
        return Err(FeedbackError::NonFiniteResult);
    }
    Ok(())
}

/// ‖(x, y)‖₂ and its reciprocal, computed on (x, y)/max(|x|, |y|) (no overflow, no underflow);
/// (0, 0) for a zero row.
fn norm_and_inverse<T: Real>(x: T, y: T) -> (T, T) {
    let big = if x.abs() > y.abs() { x.abs() } else { y.abs() };
    if big == T::zero() || !big.is_finite() {
        return (big, T::zero());
    }
    let r = T::one() / big;
    let (sx, sy) = (x * r, y * r);
    let s = (sx * sx + sy * sy).sqrt();
    (big * s, r / s)
}

/// ‖r‖₂ computed on r / max|r_j| (no overflow, no underflow), as `solve_decoupling` does; 0
/// for a zero row.
fn row_norm<T: Real>(r: &[T]) -> T {
    let big = r
        .iter()
        .fold(T::zero(), |b, x| if x.abs() > b { x.abs() } else { b });
    if big == T::zero() {
        return big;
    }
    let mut sum = T::zero();
    for x in r {
        let s = x.abs() / big;
        sum += s * s;
    }
    big * sum.sqrt()
}

/// Length of the scratch [`invert_decoupling`] needs (m² suffice; m² + m kept for callers
/// sized by the earlier column-by-column form).
pub const fn invert_scratch_len(m: usize) -> usize {
    m * m + m
}

/// One step: from z(0), the reference z_r(0) and v_r, and per stage k the inverse decoupling
/// matrix M_k (N blocks of m×m) and b(x_k) (N blocks of m), forms the unconstrained optimum and
/// the rows' right-hand sides; if the optimum satisfies every row it is the QP's solution (the
/// screen: 0 iterations, no solver), else writes the rows of the input limits (for m = 1 they
/// are simple bounds on v, see [`NfTables::input_bounds`]) and solves the QP, warm-started from the active set of the last constrained step (its factor kept when
/// the rows' values did not change, rebuilt from the ids when they did), and leaves V in
/// `st.z`.
#[allow(clippy::too_many_arguments)]
pub fn step<T: Real, const NZ: usize, const M: usize>(
    t: &NfTables<'_, T>,
    st: &mut NfState<'_, T>,
    z0: &[T],
    zr0: &[T],
    vr: &[T],
    minv: &[T],
    b: &[T],
) -> Result<QpInfo, QpError> {
    let (nz, nv, nd, r0) = (t.nz, t.nv(), t.nd(), t.input_rows());
    if (nz, t.m) != (NZ, M) {
        return Err(QpError::Dimension {
            what: "nz, m",
            expected: NZ * M,
            got: nz * t.m,
        });
    }
    // e0 = z(0) − z_r(0), with the sizes as constants from here on (short products unrolled).
    let mut e0 = [T::zero(); NZ];
    for (e, (a, r)) in e0.iter_mut().zip(z0.iter().zip(zr0)) {
        *e = *a - *r;
    }
    unconstrained::<T, NZ, M>(t, st, &e0, vr);
    if t.input_bounds {
        input_bounds(t, st, minv, b);
    } else {
        input_rhs::<T, M>(t, st.v, minv, b);
    }
    // Output rows: s·z_idx = s·(S_x z0 + S_u V) ≤ s·bound; slack rows −ε ≤ 0.
    for (i, &idx) in t.out_index.iter().enumerate() {
        st.v[r0 + i] =
            t.out_bound[i] - t.out_sign[i] * dot(&t.sx[idx * nz..(idx + 1) * nz], &z0[..nz]);
    }
    for c in 0..t.ns {
        st.v[r0 + t.out_index.len() + c] = T::zero();
    }
    if screen::<T, M>(t, st, minv) {
        // The unconstrained V (with every slack 0, which then is optimal: H is block diagonal
        // and ε ≥ 0 is the only row a slack's gradient ρ > 0 presses on) satisfies every row.
        st.z[..nv].copy_from_slice(&st.z_unc[..nv]);
        for e in st.z[nv..nd].iter_mut() {
            *e = T::zero();
        }
        // As a solve ending at the unconstrained optimum: no active set to warm-start from.
        DenseSolver::<T>::clear_active_set(st.iwork);
        return Ok(QpInfo::new(crate::qp::QpStatus::Solved, 0, 0));
    }
    // The QP's linear term, needed only now.
    linear_term::<T, NZ, M>(t, st, &e0, vr);
    if !t.input_bounds {
        if write_input_rows(t, st.w, minv) {
            // New values in rows of the same structure: the solver rebuilds its row tables and
            // the factor of its kept active set (the warm start) from the ids.
            DenseSolver::<T>::rows_changed(st.iwork);
        }
        input_rows_times::<T, M>(t, minv, st.z_unc, st.wz);
    }
    for r in r0..t.m_in() {
        st.wz[r] = dot(&st.w[r * nd..(r + 1) * nd], &st.z_unc[..nd]);
    }
    let qp = DenseQp::from_validated(t.dims(), t.linv, &[], st.w);
    let mut solver = DenseSolver::new(qp, st.work, st.iwork, t.settings)?;
    let step = QpStep::new(st.f).ineq(&st.v[..t.m_in()]);
    let step = if t.input_bounds {
        step.bounds(st.lb, st.ub)
    } else {
        step
    };
    solver.solve_from_unconstrained_rows(&step, st.z_unc, st.wz, st.z)
}

/// Right-hand sides of the input rows: stage k, input j: row 2(k m + j) upper, 2(k m + j) + 1
/// lower.
fn input_rhs<T: Real, const M: usize>(t: &NfTables<'_, T>, v: &mut [T], minv: &[T], b: &[T]) {
    let m = M;
    for k in 0..t.horizon {
        let mk = &minv[k * m * m..(k + 1) * m * m];
        let bk = &b[k * m..(k + 1) * m];
        for j in 0..m {
            let mb = dotn::<T, M>(&mk[j * m..(j + 1) * m], bk);
            v[2 * (k * m + j)] = bound_or_none(t.u_max[j], mb, true);
            v[2 * (k * m + j) + 1] = bound_or_none(t.u_min[j], mb, false);
        }
    }
}

/// m = 1: the limits of stage k as the interval of v_k, u_min ≤ μ_k(v_k − b_k) ≤ u_max with
/// μ_k = M_k, i.e. v_k between b_k + u_min/μ_k and b_k + u_max/μ_k (ordered by the sign of
/// μ_k); an absent limit stays "none", and so do the slacks' bounds (their rows are in W).
fn input_bounds<T: Real>(t: &NfTables<'_, T>, st: &mut NfState<'_, T>, minv: &[T], b: &[T]) {
    let none = T::lit(crate::qp::NO_BOUND);
    let (lo, hi) = (t.u_min[0], t.u_max[0]);
    for k in 0..t.horizon {
        let (mu, bk) = (minv[k], b[k]);
        let from_max = (!crate::qp::no_upper(hi)).then(|| bk + hi / mu);
        let from_min = (!crate::qp::no_lower(lo)).then(|| bk + lo / mu);
        let (l, u) = if mu > T::zero() {
            (from_min, from_max)
        } else {
            (from_max, from_min)
        };
        st.lb[k] = l.unwrap_or(-none);
        st.ub[k] = u.unwrap_or(none);
    }
    for k in t.nv()..t.nd() {
        st.lb[k] = -none;
        st.ub[k] = none;
    }
}

/// Writes the input rows of W (only the stage-k block of a stage-k row is non-zero; the rest
/// stays zero from [`init_rows`]): row 2(km + j) is row j of M_k, row 2(km + j) + 1 its
/// negation. Returns whether any entry changed.
fn write_input_rows<T: Real>(t: &NfTables<'_, T>, w: &mut [T], minv: &[T]) -> bool {
    let (m, nd) = (t.m, t.nd());
    let mut changed = false;
    for k in 0..t.horizon {
        let mk = &minv[k * m * m..(k + 1) * m * m];
        for j in 0..m {
            let (ru, rl) = (2 * (k * m + j), 2 * (k * m + j) + 1);
            let row = &mk[j * m..(j + 1) * m];
            let upper = &mut w[ru * nd + k * m..ru * nd + (k + 1) * m];
            // Bitwise: a NaN entry never compares equal, so it is always "changed".
            changed |= upper.iter().zip(row).any(|(a, b)| a != b);
            upper.copy_from_slice(row);
            for (dst, &mc) in w[rl * nd + k * m..rl * nd + (k + 1) * m]
                .iter_mut()
                .zip(row)
            {
                *dst = -mc;
            }
        }
    }
    changed
}

/// W z_unc on the input rows, from their stage blocks alone.
fn input_rows_times<T: Real, const M: usize>(
    t: &NfTables<'_, T>,
    minv: &[T],
    z_unc: &[T],
    wz: &mut [T],
) {
    let m = M;
    for k in 0..t.horizon {
        let mk = &minv[k * m * m..(k + 1) * m * m];
        let vk = &z_unc[k * m..(k + 1) * m];
        for j in 0..m {
            let s = dotn::<T, M>(&mk[j * m..(j + 1) * m], vk);
            wz[2 * (k * m + j)] = s;
            wz[2 * (k * m + j) + 1] = -s;
        }
    }
}

/// V_unc = 1 ⊗ v_r + K_e e0 (−ρ/w on a slack: H is block diagonal in V and the slacks),
/// e0 = z(0) − z_r(0).
fn unconstrained<T: Real, const NZ: usize, const M: usize>(
    t: &NfTables<'_, T>,
    st: &mut NfState<'_, T>,
    e0: &[T; NZ],
    vr: &[T],
) {
    let nv = t.nv();
    for i in 0..t.nd() {
        let k = if i >= nv {
            -t.soft[0] / t.soft[1]
        } else {
            vr[i % M]
        };
        st.z_unc[i] = k + dotn::<T, NZ>(&t.k_e[i * NZ..(i + 1) * NZ], e0);
    }
}

/// The QP's linear term F = F_e e0 − H_v v_r (+ ρ on a slack), needed only when the
/// unconstrained optimum is not the answer.
fn linear_term<T: Real, const NZ: usize, const M: usize>(
    t: &NfTables<'_, T>,
    st: &mut NfState<'_, T>,
    e0: &[T; NZ],
    vr: &[T],
) {
    let nv = t.nv();
    for i in 0..t.nd() {
        let f = if i >= nv { t.soft[0] } else { T::zero() };
        st.f[i] = f + dotn::<T, NZ>(&t.f_e[i * NZ..(i + 1) * NZ], e0)
            - dotn::<T, M>(&t.h_v[i * M..(i + 1) * M], vr);
    }
}

/// The dot product of the first N entries (N a constant: the loop is unrolled).
#[inline(always)]
fn dotn<T: Real, const N: usize>(a: &[T], b: &[T]) -> T {
    let (a, b) = (&a[..N], &b[..N]);
    let mut s = T::zero();
    for j in 0..N {
        s += a[j] * b[j];
    }
    s
}

/// Whether the unconstrained V (slacks 0) satisfies every input and output row (`st.v` holds
/// the right-hand sides, `st.lb`/`st.ub` the bounds when the limits are bounds). A non-finite
/// entry fails the test (the solver then reports it).
fn screen<T: Real, const M: usize>(t: &NfTables<'_, T>, st: &NfState<'_, T>, minv: &[T]) -> bool {
    let (m, nv, r0) = (M, t.nv(), t.input_rows());
    let (z_unc, v) = (&*st.z_unc, &*st.v);
    if t.input_bounds {
        for ((z, l), u) in z_unc[..nv].iter().zip(&*st.lb).zip(&*st.ub) {
            // NaN fails: `inside` is false then.
            let inside = z >= l && z <= u;
            if !inside {
                return false;
            }
        }
    } else {
        for k in 0..t.horizon {
            let mk = &minv[k * m * m..(k + 1) * m * m];
            let vk = &z_unc[k * m..(k + 1) * m];
            for j in 0..m {
                let s = dotn::<T, M>(&mk[j * m..(j + 1) * m], vk);
                if !(s <= v[2 * (k * m + j)] && -s <= v[2 * (k * m + j) + 1]) {
                    return false;
                }
            }
        }
    }
    for (i, (&idx, &sign)) in t.out_index.iter().zip(t.out_sign).enumerate() {
        let y = sign * dot(&t.su[idx * nv..(idx + 1) * nv], &z_unc[..nv]);
        // NaN fails: `holds` is false then.
        let holds = y <= v[r0 + i];
        if !holds {
            return false;
        }
    }
    true
}

/// The right-hand side of an input row: u_max + (M b)_j for the upper row, −u_min − (M b)_j for
/// the lower; an absent bound stays "none".
fn bound_or_none<T: Real>(bound: T, mb: T, upper: bool) -> T {
    let none = T::lit(crate::qp::NO_BOUND);
    if upper {
        if crate::qp::no_upper(bound) {
            none
        } else {
            bound + mb
        }
    } else if crate::qp::no_lower(bound) {
        none
    } else {
        -bound - mb
    }
}

/// The predicted z(1..N) = S_x z0 + S_u V (N·nz) of a solution V, by the recursion
/// z(k+1) = A z(k) + B v(k) with A, B the first blocks of S_x and S_u (the chain is time
/// invariant): O(N·nz·(nz + m)) instead of the dense O(N·nz·N·m).
pub fn predict<T: Real>(t: &NfTables<'_, T>, z0: &[T], v: &[T], out: &mut [T]) {
    let (nz, nv, m) = (t.nz, t.nv(), t.m);
    for k in 0..t.horizon {
        let (done, rest) = out.split_at_mut(k * nz);
        let prev: &[T] = if k == 0 {
            &z0[..nz]
        } else {
            &done[(k - 1) * nz..]
        };
        let vk = &v[k * m..(k + 1) * m];
        for (i, o) in rest[..nz].iter_mut().enumerate() {
            *o = dot(&t.sx[i * nz..(i + 1) * nz], prev) + dot(&t.su[i * nv..i * nv + m], vk);
        }
    }
}

/// [`predict`] with the sizes as constants (the emitted controller's path): z(k+1) = A z(k) +
/// B v(k) with A (NZ × NZ) and B (NZ × M) as arrays, so the short products are unrolled
/// instead of run as loops of unknown length. `v` holds N·M entries, `out` N·NZ.
pub fn predict_fixed<T: Real, const NZ: usize, const M: usize>(
    a: &[[T; NZ]; NZ],
    b: &[[T; M]; NZ],
    z0: &[T],
    v: &[T],
    out: &mut [T],
) {
    let mut prev = [T::zero(); NZ];
    prev.copy_from_slice(&z0[..NZ]);
    for (vk, ok) in v.chunks_exact(M).zip(out.chunks_exact_mut(NZ)) {
        let mut next = [T::zero(); NZ];
        for i in 0..NZ {
            let mut s = T::zero();
            for j in 0..NZ {
                s += a[i][j] * prev[j];
            }
            for j in 0..M {
                s += b[i][j] * vk[j];
            }
            next[i] = s;
        }
        ok.copy_from_slice(&next);
        prev = next;
    }
}

/// u = A⁻¹(v0 − b) from M = A⁻¹, clamped into [u_min, u_max] (the QP's rows already keep it
/// there up to the solver's tolerance; the clamp removes that rounding, and is the whole
/// fallback when the QP was not solved). Writes u (m).
pub fn apply<T: Real>(t: &NfTables<'_, T>, minv0: &[T], v0: &[T], b0: &[T], u: &mut [T]) {
    let m = t.m;
    for j in 0..m {
        let mut s = T::zero();
        for c in 0..m {
            s += minv0[j * m + c] * (v0[c] - b0[c]);
        }
        let lo = t.u_min[j];
        let hi = t.u_max[j];
        if !crate::qp::no_upper(hi) && s > hi {
            s = hi;
        }
        if !crate::qp::no_lower(lo) && s < lo {
            s = lo;
        }
        u[j] = s;
    }
}

/// One Newton step x ← x − J(x)⁻¹(Φ(x) − z) for recovering x from z when Σr = n; `jac` (n×n)
/// and `res` = Φ(x) − z (n) are overwritten. Returns false (x unchanged) when J is singular or
/// the step is not finite.
pub fn newton_update<T: Real>(x: &mut [T], jac: &mut [T], res: &mut [T]) -> bool {
    let n = x.len();
    if crate::linalg::solve_in_place(jac, n, res, 1).is_err() || res.iter().any(|r| !r.is_finite())
    {
        return false;
    }
    for (xi, ri) in x.iter_mut().zip(res.iter()) {
        *xi -= *ri;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feedback::solve_decoupling;

    #[test]
    fn inverse_of_decoupling_and_clamped_input() {
        let a = [2.0_f64, 1.0, 1.0, 3.0];
        let mut inv = [0.0; 4];
        let mut col = [0.0; 6];
        invert_decoupling(&a, 2, &mut inv, &mut col, 1e-9).unwrap();
        // A · A⁻¹ = I
        for i in 0..2 {
            for j in 0..2 {
                let s: f64 = (0..2).map(|k| a[i * 2 + k] * inv[k * 2 + j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        let singular = [1.0_f64, 2.0, 2.0, 4.0];
        assert!(invert_decoupling(&singular, 2, &mut inv, &mut col, 1e-9).is_err());
    }

    #[test]
    fn closed_form_2x2_inverse_matches_the_law_solve() {
        // The closed form against m solves of the law's rule (the factorisation), and the same
        // refusals: scale-free ratio, a zero row, non-finite entries.
        let mut seed = 3u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        };
        for case in 0..2000 {
            let scale = [1e-8, 1.0, 1e8][case % 3];
            let a = [next() * scale, next(), next() * scale, next()];
            let mut inv = [0.0; 4];
            let mut col = [0.0; 6];
            let got = invert_decoupling(&a, 2, &mut inv, &mut col, 1e-9);
            let mut want = [0.0; 4];
            let mut refused = false;
            for j in 0..2 {
                let mut s = a;
                let mut w = [0.0, 0.0];
                w[j] = 1.0;
                match solve_decoupling(&mut s, &[], 2, &mut w, 1e-9) {
                    Ok(()) => (want[j], want[2 + j]) = (w[0], w[1]),
                    Err(_) => refused = true,
                }
            }
            assert_eq!(got.is_err(), refused, "case {case}: {a:?}");
            if !refused {
                for (g, w) in inv.iter().zip(&want) {
                    assert!(
                        (g - w).abs() <= 1e-9 * w.abs().max(1.0 / scale),
                        "{inv:?} vs {want:?}"
                    );
                }
            }
        }
        let mut inv = [0.0; 4];
        let mut col = [0.0; 6];
        assert!(matches!(
            invert_decoupling(&[0.0, 0.0, 1.0, 2.0], 2, &mut inv, &mut col, 1e-9),
            Err(FeedbackError::SingularDecoupling { .. })
        ));
        assert!(matches!(
            invert_decoupling(&[1e-12, 1.0, 1.0, 1e12], 2, &mut inv, &mut col, 1e-9),
            Err(FeedbackError::SingularDecoupling { .. })
        ));
        assert_eq!(
            invert_decoupling(&[f64::NAN, 0.0, 0.0, 1.0], 2, &mut inv, &mut col, 1e-9),
            Err(FeedbackError::NonFiniteResult)
        );
        // m = 3 keeps the factorisation: A · A⁻¹ = I.
        let a = [2.0_f64, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 4.0];
        let mut inv = [0.0; 9];
        let mut col = [0.0; 12];
        invert_decoupling(&a, 3, &mut inv, &mut col, 1e-9).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| a[i * 3 + k] * inv[k * 3 + j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn newton_refuses_singular_jacobian() {
        let mut x = [1.0_f64, 2.0];
        let mut j = [0.0, 0.0, 0.0, 0.0];
        let mut r = [1.0, 1.0];
        assert!(!newton_update(&mut x, &mut j, &mut r));
        assert_eq!(x, [1.0, 2.0]);
        let mut j = [2.0, 0.0, 0.0, 4.0];
        let mut r = [1.0, 1.0];
        assert!(newton_update(&mut x, &mut j, &mut r));
        assert_eq!(x, [0.5, 1.75]);
    }
}
