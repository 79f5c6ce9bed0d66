//! The receding-horizon step (2.113)–(2.114): from the measured state, set up the condensed QP
//! (2.116)–(2.119), solve it, and apply the first input u(k+0) of the optimal sequence.
//!
//! Everything that does not depend on the measurement is fixed data ([`MpcData`], emitted as
//! constants by `#[linear_mpc]`): the inverse factor of H (2.135), the constraint matrices W and
//! G in the decision vector, and the matrices that map the *parameter vector*
//!
//! ```text
//! p = [ x(0) ; x_r ; u_r ; e ; u(−1) ]      (segments absent when unused)
//! ```
//!
//! to the per-step data: F = F_p p + f0 (2.136 plus the reference terms), v = v_p p + v0,
//! q = q_p p + q0, and the unconstrained optimum z = K_p p + k0 (K_p = −H⁻¹F_p) that the dual
//! active-set solver starts from. `x_r`, `u_r` are the state and input reference, `e` the
//! constant disturbance term B·d̂ of the offset-free model, `u(−1)` the input applied last
//! (for rate bounds). So a step costs a few matrix–vector products and the QP iterations.
//!
//! The decision vector z is U = [u(0); …; u(N−1)] (2.129), followed by one slack per softened
//! output channel when soft constraints are declared; with prestabilisation (u = −Kx + v) U is
//! recovered as U = T_z z + T_p p.

pub mod fixed;
pub mod kalman;
pub mod limits;
pub mod nonlinear;
pub mod normal_form;
pub mod place;
pub mod prune;
pub mod tables;
mod workspace;

pub use workspace::Workspace;

use crate::Real;
use crate::linalg::dot;
use crate::qp::dense::{DenseQp, DenseSolver};
use crate::qp::screen::{Screen, Screened, affine, paired, pairs_extend, pruned_rows};
use crate::qp::{QpDims, QpError, QpSettings, QpStatus, QpStep};

/// Where the segments of the parameter vector p start (`None`: segment absent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// State reference x_r (n entries).
    pub x_ref: Option<usize>,
    /// Input reference u_r (m entries).
    pub u_ref: Option<usize>,
    /// Disturbance term e = B d̂ of the offset-free model (n entries).
    pub dist: Option<usize>,
    /// Previous input u(−1) (m entries), for rate bounds.
    pub u_prev: Option<usize>,
}

/// The cost of the condensed QP (2.135)–(2.136): H through its inverse factor, the linear term
/// F = F_p p + f0 and the unconstrained optimum z = K_p p + k0 (K_p = −H⁻¹F_p).
#[derive(Debug, Clone, Copy)]
pub struct Cost<'a, T> {
    /// Inverse Cholesky factor L⁻¹ of H (H = LLᵀ), nz×nz lower triangular.
    pub linv: &'a [T],
    /// F_p (nz×np).
    pub f_p: &'a [T],
    /// Constant part f0 of F (nz; the slack penalty), `None`: zero.
    pub f0: Option<&'a [T]>,
    /// K_p = −H⁻¹F_p (nz×np).
    pub k_p: &'a [T],
    /// Constant part k0 = −H⁻¹f0 of the unconstrained optimum (nz), `None`: zero.
    pub k0: Option<&'a [T]>,
}

/// The inequality rows W z ≤ v (2.118), v = v_p p + v0, with `dims.m_in` > 0 rows.
#[derive(Debug, Clone, Copy)]
pub struct Inequality<'a, T> {
    /// W (m_in×nz).
    pub w: &'a [T],
    /// W K_p (m_in×np): the rows at the unconstrained optimum, W z_unc = W K_p p + W k0, so the
    /// solver's first feasibility test needs no product with W.
    pub wk_p: &'a [T],
    /// W k0 (m_in).
    pub wk0: &'a [T],
    /// v_p (m_in×np).
    pub v_p: &'a [T],
    /// Constant part v0 of v (m_in).
    pub v0: &'a [T],
}

/// The equality rows G z = q (2.117), q = q_p p + q0, with `dims.m_eq` > 0 rows.
#[derive(Debug, Clone, Copy)]
pub struct Equality<'a, T> {
    /// G (m_eq×nz).
    pub g: &'a [T],
    /// q_p (m_eq×np).
    pub q_p: &'a [T],
    /// Constant part q0 of q (m_eq).
    pub q0: &'a [T],
}

/// Simple bounds lb ≤ z ≤ ub (2.119), nz each (present when `dims.bounds`).
#[derive(Debug, Clone, Copy)]
pub struct Bounds<'a, T> {
    /// Lower bounds.
    pub lb: &'a [T],
    /// Upper bounds.
    pub ub: &'a [T],
}

/// Prestabilisation u = −K̃x + v: the input sequence is U = T_z z + T_p p.
#[derive(Debug, Clone, Copy)]
pub struct Prestabilisation<'a, T> {
    /// T_z (N·m×nz).
    pub t_z: &'a [T],
    /// T_p (N·m×np).
    pub t_p: &'a [T],
}

/// Rate bounds du_min ≤ u(k) − u(k−1) ≤ du_max (m each).
#[derive(Debug, Clone, Copy)]
pub struct RateLimits<'a, T> {
    /// Lower rate bounds.
    pub du_min: &'a [T],
    /// Upper rate bounds.
    pub du_max: &'a [T],
}

/// The input limits the fallback input is clipped to.
#[derive(Debug, Clone, Copy)]
pub struct InputLimits<'a, T> {
    /// Input bounds (m each; ±1e30 = none).
    pub u_min: &'a [T],
    /// Upper input bounds.
    pub u_max: &'a [T],
    /// Rate bounds, when declared.
    pub rate: Option<RateLimits<'a, T>>,
}

/// Offset-free tracking: the model of the disturbance term e = B d̂ and the observer of d̂.
#[derive(Debug, Clone, Copy)]
pub struct Disturbance<'a, T> {
    /// Model A (n×n).
    pub a: &'a [T],
    /// Model B (n×m).
    pub b: &'a [T],
    /// Observer gain L (m×n): d̂ ← d̂ + L (x − A x⁻ − B(u⁻ + d̂)). `None`: d̂ is estimated
    /// elsewhere (the Kalman filter of `observer = kalman`).
    pub l_obs: Option<&'a [T]>,
}

/// Output tracking: the steady-state target map of an output reference y_r = C x.
#[derive(Debug, Clone, Copy)]
pub struct Target<'a, T> {
    /// Number of tracked outputs y = Cx.
    pub ny: usize,
    /// [x_s; u_s] = M [d̂; y_r], (n+m)×(m+ny).
    pub m: &'a [T],
}

/// The fixed data of a condensed MPC problem, grouped by part; an absent part is `None`.
/// Matrices are row-major.
#[derive(Debug, Clone, Copy)]
pub struct MpcData<'a, T> {
    /// States n.
    pub nx: usize,
    /// Inputs m.
    pub nu: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Length of the parameter vector p.
    pub np: usize,
    /// Sizes of the QP; `dims.n` = N·m + number of slacks.
    pub dims: QpDims,
    /// Segments of p.
    pub layout: Layout,
    /// H, F and the unconstrained optimum.
    pub cost: Cost<'a, T>,
    /// Inequality rows (2.118).
    pub ineq: Option<Inequality<'a, T>>,
    /// Equality rows (2.117).
    pub eq: Option<Equality<'a, T>>,
    /// Simple bounds on z (2.119).
    pub bounds: Option<Bounds<'a, T>>,
    /// U = T_z z + T_p p (`None`: U = the first N·m entries of z).
    pub prestab: Option<Prestabilisation<'a, T>>,
    /// Input and rate limits, for the fallback input.
    pub limits: InputLimits<'a, T>,
    /// Offset-free tracking's disturbance model and observer.
    pub disturbance: Option<Disturbance<'a, T>>,
    /// Output tracking's target map.
    pub target: Option<Target<'a, T>>,
    /// Rows proved never active for a declared box of states ([`prune`]), left out of the
    /// steps whose state is in the box.
    pub prune: Option<prune::Pruning<'a, T>>,
}

impl<'a, T: Copy> MpcData<'a, T> {
    /// The rows' tables (W, W K_p, W k0, v_p, v0), empty without rows.
    fn rows(&self) -> Inequality<'a, T> {
        self.ineq.unwrap_or(Inequality {
            w: &[],
            wk_p: &[],
            wk0: &[],
            v_p: &[],
            v0: &[],
        })
    }

    /// The equalities' tables (G, q_p, q0), empty without equalities.
    fn equalities(&self) -> Equality<'a, T> {
        self.eq.unwrap_or(Equality {
            g: &[],
            q_p: &[],
            q0: &[],
        })
    }

    /// These tables with the limits a controller keeps (and changes at run time) in place of
    /// the declared ones: the rows' constant part v0, the simple bounds and the input limits.
    #[inline]
    pub fn with_limits<'b>(
        self,
        v0: &'b [T],
        bounds: Option<Bounds<'b, T>>,
        limits: InputLimits<'b, T>,
    ) -> MpcData<'b, T>
    where
        'a: 'b,
    {
        let data: MpcData<'b, T> = self;
        MpcData {
            ineq: data.ineq.map(|i| Inequality { v0, ..i }),
            bounds,
            limits,
            ..data
        }
    }

    /// These tables with the pruned rows kept only when `on` (a controller whose limits changed
    /// so that the proof no longer holds passes `false`: [`prune::holds`]).
    #[inline]
    pub fn pruned_if(self, on: bool) -> Self {
        MpcData {
            prune: self.prune.filter(|_| on),
            ..self
        }
    }

    /// (lb, ub), empty without simple bounds.
    fn lb_ub(&self) -> (&'a [T], &'a [T]) {
        self.bounds.map_or((&[], &[]), |b| (b.lb, b.ub))
    }
}

/// The outcome of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MpcStatus {
    /// The QP was solved; u is the optimal first input.
    Solved,
    /// The constraints cannot be met (e.g. a hard state bound violated at x(0) that no input
    /// can restore); u is the fallback input.
    Infeasible,
    /// The solver's iteration limit was reached and no feasible plan was at hand; u is the
    /// fallback input: the unconstrained optimum clipped to the input and rate bounds, which
    /// ignores state and output bounds (see [`Candidate::ShiftedPlan`] for when it is avoided).
    MaxIterations,
    /// The caller's deadline (`step_until`) stopped the solver and no feasible plan was at
    /// hand; u is the fallback input, as for [`MpcStatus::MaxIterations`].
    TimeLimit,
    /// The solver broke down numerically; u is the fallback input.
    NumericalError,
    /// The solve did not finish (the reason given), and u is from an input sequence checked
    /// to meet every constraint of this step's QP at the measured state — input, rate, state
    /// and output bounds and equalities, to the solver's tolerance: feasible, not optimal.
    /// The candidates are the previous plan shifted by one step (its last input held) and the
    /// clipped fallback; of those that pass, the one of lower QP cost is applied (which one is
    /// the [`Candidate`]). Checked only where the decision vector is U itself (no slacks, no
    /// prestabilisation) and the QP has rows or equalities (with input bounds alone the
    /// clipped fallback is feasible by construction and the status stays `MaxIterations`, …).
    /// When neither passes, the status is `MaxIterations`, `TimeLimit` or `NumericalError`.
    Feasible(Unfinished, Candidate),
}

/// Which feasible input sequence a [`MpcStatus::Feasible`] step applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Candidate {
    /// The previous step's sequence shifted by one step, its last input held. When the model
    /// holds and the previous step was feasible, it meets the constraints of stages 0..N−2 by
    /// construction (the receding-horizon argument); only the held last input can fail.
    ShiftedPlan,
    /// The unconstrained optimum clipped to the input and rate bounds, which here also met
    /// the state and output bounds.
    ClippedOptimum,
}

/// Why a step's QP solve did not finish (the reason carried by [`MpcStatus::Feasible`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Unfinished {
    /// The iteration limit (`settings_mut().max_iter`, `max_iterations = …`).
    MaxIterations,
    /// The caller's deadline check.
    TimeLimit,
    /// A numerical breakdown.
    NumericalError,
}

impl MpcStatus {
    /// True only for [`MpcStatus::Solved`].
    pub const fn is_solved(self) -> bool {
        matches!(self, MpcStatus::Solved)
    }

    /// True when the input sequence applied is known to meet every declared constraint of
    /// the QP at the measured state: [`MpcStatus::Solved`] and [`MpcStatus::Feasible`].
    pub const fn is_feasible(self) -> bool {
        matches!(self, MpcStatus::Solved | MpcStatus::Feasible(..))
    }
}

/// Faults of a step call, reported before anything is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MpcError {
    /// The measured state has a NaN or infinite entry (its index).
    NonFiniteState(usize),
    /// The measured state has an entry beyond ±[`state_limit`] (its index): the QP cannot
    /// resolve the declared bounds against it in this float type, and an observer would be
    /// corrupted by it. Nothing in the controller changed.
    StateOutOfRange(usize),
    /// A reference has a NaN or infinite entry (its index).
    NonFiniteReference(usize),
    /// A previewed reference has an entry not finite or beyond ±[`state_limit`] (its index in
    /// the stacked references), or its cost term overflowed; nothing in the controller changed.
    ReferenceOutOfRange(usize),
    /// Misuse of the QP interface (wrong sizes): a bug in the generated code.
    Qp(QpError),
    /// The controller could not be built for these model parameters (run-time synthesis).
    Setup(SetupError),
    /// A measured output given to the Kalman filter has a NaN or infinite entry (its index);
    /// the estimate did not change.
    NonFiniteOutput(usize),
    /// An applied input given to the Kalman filter's prediction has a NaN or infinite entry
    /// (its index); the estimate did not change.
    NonFiniteInput(usize),
    /// A bound given at run time is not valid (its index in [lower; upper]): NaN, a lower
    /// bound of +∞ or an upper one of −∞, or a lower bound above its upper one. Nothing
    /// changed.
    InvalidBound(usize),
    /// A finite bound given at run time where the declaration has none (its index in
    /// [lower; upper]): the QP has no row for it, so it cannot be imposed without recompiling
    /// (declare it, e.g. generously, to change it at run time). Nothing changed.
    UndeclaredBound(usize),
}

impl core::fmt::Display for MpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MpcError::NonFiniteState(i) => write!(f, "state entry {i} is not finite"),
            MpcError::StateOutOfRange(i) => {
                write!(
                    f,
                    "state entry {i} is beyond the controller's range (state_limit)"
                )
            }
            MpcError::NonFiniteReference(i) => write!(f, "reference entry {i} is not finite"),
            MpcError::ReferenceOutOfRange(i) => {
                write!(
                    f,
                    "previewed reference entry {i} is not finite or beyond the controller's range"
                )
            }
            MpcError::Qp(e) => write!(f, "QP interface misuse: {e}"),
            MpcError::Setup(e) => write!(f, "controller setup failed: {e}"),
            MpcError::NonFiniteOutput(i) => write!(f, "measured output entry {i} is not finite"),
            MpcError::NonFiniteInput(i) => write!(f, "applied input entry {i} is not finite"),
            MpcError::InvalidBound(i) => write!(
                f,
                "bound entry {i} (of [lower; upper]) is NaN, an infinite bound on the wrong side, or a lower bound above its upper one"
            ),
            MpcError::UndeclaredBound(i) => write!(
                f,
                "bound entry {i} (of [lower; upper]) is finite but the declaration has no such bound: declare it to change it at run time"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for MpcError {}

/// Why a controller could not be built at run time ([`build_plain`], as [`MpcError::Setup`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SetupError {
    /// The workspace or the input bounds have the wrong size (a bug in the generated code).
    WorkspaceSize,
    /// The zero-order hold failed: the model or the sample time is not finite.
    ZeroOrderHold,
    /// The discrete Riccati equation has no stabilising solution.
    Riccati,
    /// The prediction matrices overflow.
    Prediction,
    /// Condensing the cost failed.
    Condensing,
    /// The state bound rows could not be built.
    StateRows,
    /// The output bound rows could not be built.
    OutputRows,
    /// H is not (numerically) positive definite for these parameters.
    NotPositiveDefinite,
    /// H is not symmetric.
    NotSymmetric,
    /// H cannot be factored (not finite).
    NotFactorable,
    /// The tables are not finite for these parameters.
    NonFiniteTables,
}

impl core::fmt::Display for SetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SetupError::WorkspaceSize => "workspace or bounds of the wrong size",
            SetupError::ZeroOrderHold => "zero-order hold failed: model or sample time not finite",
            SetupError::Riccati => "the Riccati equation has no stabilising solution",
            SetupError::Prediction => "the prediction overflows",
            SetupError::Condensing => "condensing failed",
            SetupError::StateRows => "state bound rows",
            SetupError::OutputRows => "output bound rows",
            SetupError::NotPositiveDefinite => {
                "H is not (numerically) positive definite for these parameters"
            }
            SetupError::NotSymmetric => "H is not symmetric",
            SetupError::NotFactorable => "H cannot be factored (not finite)",
            SetupError::NonFiniteTables => "the tables are not finite for these parameters",
        })
    }
}

impl From<SetupError> for MpcError {
    fn from(e: SetupError) -> Self {
        MpcError::Setup(e)
    }
}

impl From<QpError> for MpcError {
    fn from(e: QpError) -> Self {
        MpcError::Qp(e)
    }
}

/// What a step of a generated controller returns: u(k+0) and how it went. The whole optimal
/// sequence (2.114) stays in the controller (its `u_seq()`), so a step copies only u.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<T, const NU: usize> {
    /// The input to apply now, u(k+0).
    pub u: [T; NU],
    /// Solved, or why not (then `u` is the fallback input).
    pub status: MpcStatus,
    /// QP iterations (active-set changes).
    pub iterations: u32,
    /// Largest slack of the softened constraints (0 when none is declared or none is needed).
    pub max_slack: T,
}

/// How a step of the runtime went ([`step`]); the input sequence is in `MpcState::u_seq`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo<T> {
    /// Solved, or why not (then the sequence is the fallback).
    pub status: MpcStatus,
    /// QP iterations (active-set changes).
    pub iterations: u32,
    /// Largest slack of the softened constraints (0 when none is declared or none is needed).
    pub max_slack: T,
}

/// The mutable state of a controller, as slices into its arrays: the borrowed view of a
/// [`Workspace`] ([`Workspace::state`]) that the runtime's functions take.
#[derive(Debug)]
pub struct MpcState<'a, T> {
    /// Dense solver workspace ([`crate::qp::dense::work_len`]).
    pub work: &'a mut [T],
    /// Dense solver integer workspace, keeps the active set for the warm start.
    pub iwork: &'a mut [usize],
    /// Parameter vector p (np).
    pub p: &'a mut [T],
    /// Linear term F (nz).
    pub f: &'a mut [T],
    /// Inequality right-hand side v (m_in).
    pub v: &'a mut [T],
    /// Equality right-hand side q (m_eq).
    pub q: &'a mut [T],
    /// Unconstrained optimum (nz).
    pub z_unc: &'a mut [T],
    /// Solution (nz).
    pub z: &'a mut [T],
    /// W z_unc (m_in).
    pub wz: &'a mut [T],
    /// Input sequence (N·m).
    pub u_seq: &'a mut [T],
    /// State reference x_r (n).
    pub x_ref: &'a mut [T],
    /// Input reference u_r (m).
    pub u_ref: &'a mut [T],
    /// Output reference y_r (ny).
    pub y_ref: &'a mut [T],
    /// Disturbance estimate d̂ (m when offset-free, else empty).
    pub d_hat: &'a mut [T],
    /// Previous measured state (n).
    pub x_prev: &'a mut [T],
    /// Previous applied input (m).
    pub u_prev: &'a mut [T],
    /// Whether `x_prev`/`u_prev` hold a previous step.
    pub have_prev: &'a mut bool,
    /// Whether the references are targets computed from `y_ref` (and d̂) at each step.
    pub output_tracking: &'a mut bool,
    /// Workspace of the ball screen ([`crate::qp::screen::work_len`]`(m_in, np)`) initialised by
    /// [`init_screen`]; empty: no screen (every step takes the full path).
    pub screen: &'a mut [T],
}

/// Initialises the ball screen's workspace `work` ([`crate::qp::screen::work_len`]`(m_in, np)`) on the
/// tables of `data`: the row norms of V_p − W K_p, once (O(m_in·np)), and no certified ball
/// yet. Must run before the first [`step`] that gets this workspace (a workspace never
/// initialised would certify wrongly). Without rows (or with a short `work`) the screen
/// answers "unavailable" and every step takes the full path.
pub fn init_screen<T: Real>(data: &MpcData<'_, T>, work: &mut [T]) {
    let r = data.rows();
    Screen::new(r.wk_p, r.wk0, r.v_p, r.v0, data.np, work);
}

/// Prepares a controller's state once, at construction: the ball screen ([`init_screen`]) and
/// the dense solver's tables ([`DenseSolver::prepare`]: row norms and pairs, the rows of H⁻¹
/// the bounds need, the cached bound columns W H⁻¹eⱼ), so a constrained step — the first one
/// too — does not compute them. Steps give the same answers with or without it.
pub fn prepare<T: Real>(data: &MpcData<'_, T>, st: &mut MpcState<'_, T>) {
    init_screen(data, st.screen);
    let dims = data.dims;
    if st.work.len() == crate::qp::dense::work_len(dims)
        && st.iwork.len() == crate::qp::dense::iwork_len(dims)
    {
        let qp = DenseQp::from_validated(dims, data.cost.linv, data.equalities().g, data.rows().w);
        if let Ok(mut solver) = DenseSolver::new(qp, st.work, st.iwork, QpSettings::dense()) {
            solver.prepare();
        }
        let r = data.rows();
        let extend = DenseSolver::<T>::row_table(st.iwork, dims)
            .is_some_and(|tab| pairs_extend(tab, &[r.v_p, r.wk_p], r.wk0, data.np));
        DenseSolver::<T>::set_parameter_pairs(st.iwork, dims, extend);
    }
}

/// [`affine`] fused with the test that every entry of y is finite and, with bounds (`lb` not
/// empty), within lb ≤ y ≤ ub: one pass instead of two on the step's hot path.
#[allow(clippy::too_many_arguments)]
fn affine_within<T: Real>(
    m: &[T],
    x: &[T],
    c: &[T],
    r: usize,
    k: usize,
    y: &mut [T],
    lb: &[T],
    ub: &[T],
) -> bool {
    let bounded = !lb.is_empty() && lb.len() >= r && ub.len() >= r;
    let mut ok = lb.is_empty() || bounded;
    for (i, yi) in y.iter_mut().enumerate().take(r) {
        let s = dot(&m[i * k..(i + 1) * k], x);
        let s = if c.is_empty() { s } else { s + c[i] };
        *yi = s;
        ok &= s.is_finite() && (!bounded || (lb[i] <= s && s <= ub[i]));
    }
    ok
}

fn check_finite<T: Real>(x: &[T]) -> Result<(), usize> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(i),
        None => Ok(()),
    }
}

/// The largest |x_i| of a measured state a step accepts: 0.01/ε of the float type
/// (4.5e13 for `f64`, 8.4e4 for `f32`).
///
/// Beyond about 0.2/ε the QP can no longer tell the declared bounds (of order 1) from rounding
/// of the state's terms: the dense solver then fails (soft state bounds came back
/// `Infeasible` from |x| ≈ 1e15 in `f64`, 3e6 in `f32`). A step refuses such a state with
/// [`MpcError::StateOutOfRange`] before anything changes — in particular before the
/// disturbance observer sees it, so one wild measurement cannot corrupt the estimate.
pub fn state_limit<T: Real>() -> T {
    T::lit(1e-2) / T::epsilon()
}

/// Checks a measured state before a step: every entry finite ([`MpcError::NonFiniteState`])
/// and within ±[`state_limit`] ([`MpcError::StateOutOfRange`]).
pub fn check_state<T: Real>(x: &[T]) -> Result<(), MpcError> {
    check_finite(x).map_err(MpcError::NonFiniteState)?;
    let lim = state_limit::<T>();
    match x.iter().position(|v| v.abs() > lim) {
        Some(i) => Err(MpcError::StateOutOfRange(i)),
        None => Ok(()),
    }
}

/// Sets the state and input references (x_r, u_r) used from the next step on; a non-finite entry
/// is an error and changes nothing.
pub fn set_reference<T: Real>(
    st: &mut MpcState<'_, T>,
    x_ref: &[T],
    u_ref: &[T],
) -> Result<(), MpcError> {
    check_finite(x_ref).map_err(MpcError::NonFiniteReference)?;
    check_finite(u_ref).map_err(|i| MpcError::NonFiniteReference(i + x_ref.len()))?;
    st.x_ref.copy_from_slice(x_ref);
    st.u_ref.copy_from_slice(u_ref);
    *st.output_tracking = false;
    Ok(())
}

/// Sets the output reference y_r; the state and input targets are then computed at every step
/// from y_r and the disturbance estimate (offset-free tracking).
pub fn set_output_reference<T: Real>(
    data: &MpcData<'_, T>,
    st: &mut MpcState<'_, T>,
    y_ref: &[T],
) -> Result<(), MpcError> {
    check_finite(y_ref).map_err(MpcError::NonFiniteReference)?;
    let ny = data.target.map_or(0, |t| t.ny);
    if data.target.is_none() || y_ref.len() != ny {
        return Err(MpcError::Qp(QpError::Dimension {
            what: "y_ref",
            expected: ny,
            got: y_ref.len(),
        }));
    }
    st.y_ref.copy_from_slice(y_ref);
    *st.output_tracking = true;
    Ok(())
}

/// One receding-horizon step from the measured state `x`: updates the disturbance estimate,
/// builds p, F, v, q, solves the QP warm-started from the previous active set, and writes the
/// input sequence to `st.u_seq`. Returns the status, the iteration count and the largest slack
/// ([`StepInfo`]).
///
/// A state that is not finite or beyond ±[`state_limit`] is an error before anything is
/// changed ([`check_state`]). When the QP is not solved, the sequence is the *fallback*: the
/// unconstrained optimum with each input clipped to its bounds (and the first one to its rate
/// bounds), so the input applied is always within bounds.
pub fn step<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
    x: &[T],
) -> Result<StepInfo<T>, MpcError> {
    step_until(data, settings, st, x, None)
}

/// [`step`] with a time budget: `stop`, when given, is called before every QP iteration and
/// a `true` ends the solve ([`MpcStatus::TimeLimit`], or [`MpcStatus::Feasible`] when a
/// feasible sequence is at hand). The check is the caller's (a clock compared with a
/// deadline, a hardware timer), so the step needs no clock itself and stays `no_std`; the
/// time after the last check is bounded by one iteration plus the fallback (O(m_in·N·m)).
pub fn step_until<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
    x: &[T],
    stop: Option<&mut dyn FnMut() -> bool>,
) -> Result<StepInfo<T>, MpcError> {
    step_preview(data, settings, st, x, stop, None)
}

/// A reference preview for [`step_preview`]: a state reference r_k for each predicted state
/// x(k), k = 1..N, in the controller's coordinates (deviations from the operating point),
/// and the table F_R (nz × N·n, emitted by `#[linear_mpc(preview = true)]`) that maps them to
/// the QP's linear term: ΔF = F_R (R − 1⊗x_r) with x_r the reference of this step (after
/// output-tracking targets are computed), since the stage cost (x_k − r_k)ᵀQ_k(x_k − r_k)
/// differs from (x_k − x_r)ᵀQ_k(x_k − x_r) only in its term linear in x_k.
#[derive(Debug)]
pub struct Preview<'a, T> {
    /// R = [r_1; …; r_N] (N·n).
    pub refs: &'a [T],
    /// F_R (nz × N·n, row-major).
    pub f_r: &'a [f64],
    /// Workspace for ΔF (nz).
    pub df: &'a mut [T],
}

/// [`step_until`] with a reference preview: ΔF ([`Preview`]) is added to the QP's F = F_p p +
/// f0; H, the rows W z ≤ v (on x, not on x − r) and L⁻¹ do not change. The unconstrained
/// optimum becomes z_unc − H⁻¹ΔF (from the stored L⁻¹, O(nz²)), and the step takes the full
/// path (the ball screen certifies from p alone). Wrong lengths are [`MpcError::Qp`]; a
/// reference entry not finite or beyond ±[`state_limit`] is [`MpcError::ReferenceOutOfRange`]
/// (its index in R) before anything changes.
pub fn step_preview<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
    x: &[T],
    stop: Option<&mut dyn FnMut() -> bool>,
    preview: Option<Preview<'_, T>>,
) -> Result<StepInfo<T>, MpcError> {
    let (n, m) = (data.nx, data.nu);
    if x.len() != n {
        return Err(MpcError::Qp(QpError::Dimension {
            what: "x",
            expected: n,
            got: x.len(),
        }));
    }
    if let Some(pv) = &preview {
        check_preview(data, pv)?;
    }
    check_state(x)?;
    observe(data, st, x);
    parameters(data, st, x);
    let df = match preview {
        Some(pv) => Some(preview_term(data, st, pv)?),
        None => None,
    };
    let (info, shortcut) = solve_step(data, settings, st, stop, df.as_deref())?;
    let (status, max_slack) = apply_sequence(data, settings, st, info.status, shortcut);
    st.x_prev.copy_from_slice(x);
    st.u_prev.copy_from_slice(&st.u_seq[..m]);
    *st.have_prev = true;
    Ok(StepInfo {
        status,
        iterations: info.iterations,
        max_slack,
    })
}

/// Sizes and range of a [`Preview`] (before the step changes anything).
fn check_preview<T: Real>(data: &MpcData<'_, T>, pv: &Preview<'_, T>) -> Result<(), MpcError> {
    let (nz, cols) = (data.dims.n, data.horizon * data.nx);
    for (what, expected, got) in [
        ("preview references", cols, pv.refs.len()),
        ("preview table", nz * cols, pv.f_r.len()),
        ("preview workspace", nz, pv.df.len()),
    ] {
        if expected != got {
            return Err(MpcError::Qp(QpError::Dimension {
                what,
                expected,
                got,
            }));
        }
    }
    let lim = state_limit::<T>();
    match pv.refs.iter().position(|r| !r.is_finite() || r.abs() > lim) {
        Some(i) => Err(MpcError::ReferenceOutOfRange(i)),
        None => Ok(()),
    }
}

/// ΔF = F_R (R − 1⊗x_r) into the preview's workspace, x_r of this step.
fn preview_term<'a, T: Real>(
    data: &MpcData<'_, T>,
    st: &MpcState<'_, T>,
    pv: Preview<'a, T>,
) -> Result<&'a mut [T], MpcError> {
    let (n, cols) = (data.nx, data.horizon * data.nx);
    for (j, d) in pv.df.iter_mut().enumerate() {
        let row = &pv.f_r[j * cols..(j + 1) * cols];
        let mut s = T::zero();
        for (c, (f, r)) in row.iter().zip(pv.refs).enumerate() {
            s += T::lit(*f) * (*r - st.x_ref[c % n]);
        }
        *d = s;
    }
    check_finite(pv.df).map_err(MpcError::ReferenceOutOfRange)?;
    Ok(pv.df)
}

/// z_unc ← z_unc − H⁻¹ df with H⁻¹ = L⁻ᵀL⁻¹ (L⁻¹ stored lower triangular); `y` (nz) is
/// scratch.
fn shift_unconstrained<T: Real>(data: &MpcData<'_, T>, df: &[T], z_unc: &mut [T], y: &mut [T]) {
    let nz = data.dims.n;
    let l = data.cost.linv;
    for i in 0..nz {
        y[i] = dot(&l[i * nz..i * nz + i + 1], &df[..i + 1]);
    }
    for (j, z) in z_unc.iter_mut().enumerate().take(nz) {
        let mut s = T::zero();
        for i in j..nz {
            s += l[i * nz + j] * y[i];
        }
        *z -= s;
    }
}

/// The QP of a step: the unconstrained optimum, the ball-screen shortcut when it certifies
/// it (never with a preview term `df`), else the warm-started dual active-set solve. Returns
/// the solver's outcome and whether the shortcut was taken.
fn solve_step<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
    stop: Option<&mut dyn FnMut() -> bool>,
    df: Option<&[T]>,
) -> Result<(crate::qp::QpInfo, bool), MpcError> {
    let (nz, np, dims) = (data.dims.n, data.np, data.dims);
    let num = data.horizon * data.nu;
    let (lb, ub) = data.lb_ub();
    let unc_ok = affine_within(
        data.cost.k_p,
        st.p,
        data.cost.k0.unwrap_or(&[]),
        nz,
        np,
        st.z_unc,
        if dims.bounds { lb } else { &[] },
        ub,
    );
    let rows = data.rows();
    if let Some(df) = df {
        shift_unconstrained(data, df, st.z_unc, st.z);
    }

    // The unconstrained optimum z_unc = K_p p + k0 (2.136) is the QP's unique optimum when it
    // meets every row and bound (H is positive definite). The ball screen certifies the rows in
    // O(np) (`qp::screen`), so F, v and W z_unc are then not needed. Only taken where the full
    // path is exactly this: no equality rows (2.117), no slacks (their optimum sits on a
    // bound), an iteration budget, and a finite optimum; otherwise the full path below.
    // A screen that evaluates the rows leaves v and W z_unc, which the full path then reuses.
    let mut rows_fresh = false;
    let shortcut = df.is_none()
        && dims.m_eq == 0
        && nz == num
        && settings.max_iter > 0
        && st.work.len() == crate::qp::dense::work_len(dims)
        && st.iwork.len() == crate::qp::dense::iwork_len(dims)
        && (dims.m_in == 0 || !st.screen.is_empty())
        && unc_ok
        && {
            let out = Some((&mut *st.v, &mut *st.wz));
            let pairs = DenseSolver::<T>::parameter_pairs(st.iwork, dims);
            let r = Screen::attach(rows.wk_p, rows.wk0, rows.v_p, rows.v0, np, st.screen)
                .certify_into(st.p, out, pairs);
            rows_fresh = matches!(r, Screened::Rows { .. });
            r.feasible()
        };
    let info = if shortcut {
        settings.validate()?;
        // z = z_unc: read from z_unc below (no slacks here, nz = N·m).
        DenseSolver::<T>::clear_active_set(st.iwork);
        crate::qp::QpInfo::new(QpStatus::Solved, 0, 0)
    } else {
        let pruned = step_pruning(data, settings, st.p);
        solve_qp(data, settings, st, (stop, df), (rows_fresh, pruned))?
    };
    Ok((info, shortcut))
}

/// From the solver's outcome to the sequence applied: the solution, or on a limit a sequence
/// checked feasible ([`choose_feasible`]), else the clipped fallback; inputs projected onto
/// their bounds. Returns the step's status and the largest slack.
fn apply_sequence<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
    qp_status: QpStatus,
    shortcut: bool,
) -> (MpcStatus, T) {
    let (m, nz, dims) = (data.nu, data.dims.n, data.dims);
    let num = data.horizon * m;
    let status = match qp_status {
        QpStatus::Solved => MpcStatus::Solved,
        QpStatus::PrimalInfeasible => MpcStatus::Infeasible,
        QpStatus::MaxIterations => MpcStatus::MaxIterations,
        QpStatus::TimeLimit => MpcStatus::TimeLimit,
        QpStatus::NonFiniteData | QpStatus::NumericalError => MpcStatus::NumericalError,
    };
    // (The shortcut's z is the finite z_unc.)
    let solved = status.is_solved() && (shortcut || check_finite(st.z).is_ok());
    let mut status = if status.is_solved() && !solved {
        MpcStatus::NumericalError
    } else {
        status
    };
    let unfinished = match status {
        MpcStatus::MaxIterations => Some(Unfinished::MaxIterations),
        MpcStatus::TimeLimit => Some(Unfinished::TimeLimit),
        MpcStatus::NumericalError => Some(Unfinished::NumericalError),
        _ => None,
    };
    let mut max_slack = T::zero();
    let rows = dims.m_in + dims.m_eq > 0 && nz == num && data.prestab.is_none() && m > 0;
    let why = unfinished.filter(|_| rows);
    if why.is_some() {
        // The shifted previous plan into z (before the sequence is overwritten).
        st.z[..num - m].copy_from_slice(&st.u_seq[m..num]);
        st.z[num - m..num].copy_from_slice(&st.u_seq[num - m..num]);
    }
    write_sequence(data, st, solved, shortcut);
    if solved {
        for s in &st.z[num.min(nz)..nz] {
            max_slack = max_slack.max(*s);
        }
    } else {
        fallback(data, st);
    }
    if let Some(why) = why
        && let Some(c) = choose_feasible(data, settings, st)
    {
        if c == Candidate::ShiftedPlan {
            st.u_seq[..num].copy_from_slice(&st.z[..num]);
        }
        status = MpcStatus::Feasible(why, c);
    }
    // The solver meets bounds to its tolerance; the inputs reported are projected onto them so
    // the applied input is always within its bounds.
    if m > 0 && !(solved && data.prestab.is_none()) {
        let lim = &data.limits;
        for chunk in st.u_seq[..num].chunks_exact_mut(m) {
            for ((u, lo), hi) in chunk.iter_mut().zip(lim.u_min).zip(lim.u_max) {
                *u = u.max(*lo).min(*hi);
            }
        }
    }
    (status, max_slack)
}

/// The disturbance observer (offset-free tracking): d̂ ← d̂ + L (x − A x⁻ − B (u⁻ + d̂)).
///
/// The update is skipped (d̂ kept) when it is implausible: not finite, or taking some |d̂_j|
/// beyond the span u_max,j − u_min,j of its input (a larger input disturbance cannot be
/// compensated by any admissible input, so no such estimate is of use). So a wild measurement
/// within range moves the estimate at most once by a bounded amount, and the step after it —
/// whose innovation compares with that measurement — is skipped too: the estimate recovers in
/// two steps.
fn observe<T: Real>(data: &MpcData<'_, T>, st: &mut MpcState<'_, T>, x: &[T]) {
    let (n, m) = (data.nx, data.nu);
    let Some(Disturbance {
        a,
        b,
        l_obs: Some(l_obs),
    }) = data.disturbance
    else {
        return;
    };
    if l_obs.is_empty() || !*st.have_prev {
        return;
    }
    // The innovation into z_unc[..n], the candidate estimate into z[..m] (scratch).
    let (innov, cand) = (&mut st.z_unc[..n], &mut st.z[..m]);
    for (i, out) in innov.iter_mut().enumerate() {
        let mut s = x[i];
        for j in 0..n {
            s -= a[i * n + j] * st.x_prev[j];
        }
        for j in 0..m {
            s -= b[i * m + j] * (st.u_prev[j] + st.d_hat[j]);
        }
        *out = s;
    }
    let mut plausible = true;
    for (j, c) in cand.iter_mut().enumerate() {
        let mut s = st.d_hat[j];
        for (i, e) in innov.iter().enumerate() {
            s += l_obs[j * n + i] * *e;
        }
        let span = data.limits.u_max[j] - data.limits.u_min[j];
        let bounded = span.is_finite() && span < T::lit(crate::qp::NO_BOUND);
        plausible &= s.is_finite() && (!bounded || s.abs() <= span);
        *c = s;
    }
    if plausible {
        st.d_hat.copy_from_slice(cand);
    }
}

/// The parameter vector p = [x(0); x_r; u_r; e; u(−1)], with the targets of output tracking.
fn parameters<T: Real>(data: &MpcData<'_, T>, st: &mut MpcState<'_, T>, x: &[T]) {
    let (n, m) = (data.nx, data.nu);
    st.p[..n].copy_from_slice(x);
    if *st.output_tracking
        && let Some(Target { ny, m: m_target }) = data.target
        && !m_target.is_empty()
    {
        // [x_s; u_s] = M [d̂; y_r], written to the reference segments.
        let k = m + ny;
        for i in 0..n + m {
            let mut s = T::zero();
            for j in 0..m {
                let d = if st.d_hat.is_empty() {
                    T::zero()
                } else {
                    st.d_hat[j]
                };
                s += m_target[i * k + j] * d;
            }
            for j in 0..ny {
                s += m_target[i * k + m + j] * st.y_ref[j];
            }
            if i < n {
                st.x_ref[i] = s;
            } else {
                st.u_ref[i - n] = s;
            }
        }
    }
    if let Some(o) = data.layout.x_ref {
        st.p[o..o + n].copy_from_slice(st.x_ref);
    }
    if let Some(o) = data.layout.u_ref {
        st.p[o..o + m].copy_from_slice(st.u_ref);
    }
    if let Some(o) = data.layout.dist {
        let b = data.disturbance.map_or(&[][..], |d| d.b);
        for i in 0..n {
            let mut s = T::zero();
            for j in 0..m {
                s += b[i * m + j] * st.d_hat[j];
            }
            st.p[o + i] = s;
        }
    }
    if let Some(o) = data.layout.u_prev {
        if *st.have_prev {
            st.p[o..o + m].copy_from_slice(st.u_prev);
        } else {
            // No previous input yet: the rate bound of the first move is measured from u_r.
            st.p[o..o + m].copy_from_slice(st.u_ref);
        }
    }
}

/// Picks the input sequence of a step whose solve did not finish, between the shifted
/// previous plan (in `st.z`, its tail chosen by [`shifted_plan`]) and the clipped fallback
/// (in `st.u_seq`): those that meet every constraint of this step's QP ([`feasible`]); of two,
/// the one of lower cost ½zᵀHz + Fᵀz = ½‖Lᵀ(z − z_unc)‖² + const. `None`: neither is
/// feasible. Costs O((m_in + m_eq)·N·m + (N·m)²). Only where z is U (no slacks, no
/// prestabilisation).
fn choose_feasible<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
) -> Option<Candidate> {
    let nz = data.dims.n;
    let shifted = shifted_plan(data, settings, st);
    let clipped = feasible(data, settings, st, &st.u_seq[..nz]);
    match (shifted, clipped) {
        (false, false) => None,
        (true, false) => Some(Candidate::ShiftedPlan),
        (false, true) => Some(Candidate::ClippedOptimum),
        (true, true) => {
            let (z, u, z_unc, y) = (&*st.z, &*st.u_seq, &*st.z_unc, &mut *st.f);
            let cs = excess_cost(data, &z[..nz], z_unc, y);
            let cc = excess_cost(data, &u[..nz], z_unc, y);
            Some(if cs < cc {
                Candidate::ShiftedPlan
            } else {
                Candidate::ClippedOptimum
            })
        }
    }
}

/// Whether the previous plan shifted by one step (in `st.z`, its last input held) is feasible
/// here, with its last input u(N−1) either held or replaced by the input reference u_r (0 at
/// the origin): the feasible one, of lower cost when both are, is left in `st.z`.
///
/// The u_r tail is what makes the terminal equality x(N) = x_r (2.117) recursively feasible:
/// if the previous plan met it and the model holds, x(N+1) = A x_r + B u_r = x_r (x_r is an
/// equilibrium of u_r, checked at compile time), so the shifted plan meets every constraint of
/// this step — stages 1..N−1 are the previous plan's 2..N. Without a terminal constraint only
/// stages 1..N−1 are guaranteed, and the appended stage may leave a state bound.
fn shifted_plan<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
) -> bool {
    let (m, nz) = (data.nu, data.dims.n);
    let num = data.horizon * m;
    let held = feasible(data, settings, st, &st.z[..nz]);
    // (With N = 1 the held input is not kept elsewhere in z: only that tail is tried.)
    if m == 0 || data.horizon < 2 || st.u_ref.len() < m || st.z[num - m..num] == st.u_ref[..m] {
        return held;
    }
    let cost_held = if held {
        let (z, z_unc, y) = (&*st.z, &*st.z_unc, &mut *st.f);
        excess_cost(data, &z[..nz], z_unc, y)
    } else {
        T::zero()
    };
    st.z[num - m..num].copy_from_slice(&st.u_ref[..m]);
    let reference = feasible(data, settings, st, &st.z[..nz]);
    let better = reference && {
        let (z, z_unc, y) = (&*st.z, &*st.z_unc, &mut *st.f);
        !held || excess_cost(data, &z[..nz], z_unc, y) < cost_held
    };
    if !better {
        // Back to the held tail: the previous plan's last input, the entry before it in z.
        st.z.copy_within(num - 2 * m..num - m, num - m);
    }
    held || reference
}

/// ‖Lᵀ(z − z_unc)‖² (twice the cost above the unconstrained optimum, as H = LLᵀ): Lᵀd from
/// the stored L⁻¹ by back substitution on L⁻ᵀ y = d (upper triangular), y in `y` (nz).
fn excess_cost<T: Real>(data: &MpcData<'_, T>, z: &[T], z_unc: &[T], y: &mut [T]) -> T {
    let nz = data.dims.n;
    let l = data.cost.linv;
    let mut sum = T::zero();
    for i in (0..nz).rev() {
        let mut s = z[i] - z_unc[i];
        for j in i + 1..nz {
            s -= l[j * nz + i] * y[j];
        }
        y[i] = s / l[i * nz + i];
        sum += y[i] * y[i];
    }
    sum
}

/// Whether the sequence `z` (= U) meets every constraint of this step's QP: input and simple
/// bounds, the rate bound of the first move, the rows W z ≤ v (state, output and rate bounds,
/// v of this step's parameters) and the equalities G z = q, to the solver's tolerance
/// `tol_feas·(1 + |b|)`. A non-finite entry fails.
fn feasible<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &MpcState<'_, T>,
    z: &[T],
) -> bool {
    let (m, dims, nz) = (data.nu, data.dims, data.dims.n);
    let tol = settings.tol_feas;
    let le = |a: T, b: T| a <= b + tol * (T::one() + b.abs());
    let (lim, (lb, ub)) = (&data.limits, data.lb_ub());
    let mut ok = z.iter().all(|v| v.is_finite());
    for (k, chunk) in z.chunks_exact(m).enumerate() {
        for (j, u) in chunk.iter().enumerate() {
            ok &= le(lim.u_min[j], *u) && le(*u, lim.u_max[j]);
            if dims.bounds {
                let i = k * m + j;
                ok &= le(lb[i], *u) && le(*u, ub[i]);
            }
        }
    }
    if let Some(rate) = lim.rate.filter(|r| !r.du_min.is_empty())
        && *st.have_prev
    {
        for (j, (zj, up)) in z.iter().zip(st.u_prev.iter()).take(m).enumerate() {
            let du = *zj - *up;
            ok &= le(rate.du_min[j], du) && le(du, rate.du_max[j]);
        }
    }
    let (w, g) = (data.rows().w, data.equalities().g);
    for (i, v) in st.v[..dims.m_in].iter().enumerate() {
        if !ok {
            return false;
        }
        ok &= crate::qp::no_upper(*v) || le(dot(&w[i * nz..(i + 1) * nz], z), *v);
    }
    for (i, q) in st.q[..dims.m_eq].iter().enumerate() {
        let r = dot(&g[i * nz..(i + 1) * nz], z) - *q;
        ok &= r.abs() <= tol * (T::one() + q.abs());
    }
    ok
}

/// The rows of this step's QP proved never active ([`prune`]): the controller's pruning, when
/// the state part of `p` lies in its box and the solver's tolerance is within the proof's
/// margin ([`prune::MAX_TOL_FEAS`]).
fn step_pruning<'a, T: Real>(
    data: &MpcData<'a, T>,
    settings: &QpSettings<T>,
    p: &[T],
) -> Option<&'a [bool]> {
    data.prune
        .filter(|pr| pr.rows.len() == data.dims.m_in)
        .filter(|pr| settings.tol_feas <= T::lit(prune::MAX_TOL_FEAS) && pr.covers(p))
        .map(|pr| pr.rows)
}

/// The full path: v, W z_unc, q from p and the dense solve warm-started from the kept active set
/// (stopped by `stop`, when given, as [`step_until`] says). F = F_p p + f0 is evaluated only
/// when the least-distance attempt, which does not read it, leaves the QP to Goldfarb–Idnani.
/// The rows `pruned` marks are left out (v = +1e30: absent).
fn solve_qp<T: Real>(
    data: &MpcData<'_, T>,
    settings: &QpSettings<T>,
    st: &mut MpcState<'_, T>,
    (stop, df): (Option<&mut dyn FnMut() -> bool>, Option<&[T]>),
    (rows_fresh, pruned): (bool, Option<&[bool]>),
) -> Result<crate::qp::QpInfo, MpcError> {
    let (np, dims, nz) = (data.np, data.dims, data.dims.n);
    let (rows, eqs) = (data.rows(), data.equalities());
    // v = V_p p + v0 and W z_unc = (W K_p) p + W k0 (unless the screen left them: `rows_fresh`),
    // a pair's second row from its first when the tables' pairs were checked at construction
    // ([`prepare`]).
    // (W z_unc from the W K_p table is of z_unc before a preview shift: then from W itself.)
    let rows_given = !(rows.wk_p.is_empty() || df.is_some());
    let m_in = dims.m_in;
    let tables = DenseSolver::<T>::parameter_pairs(st.iwork, dims).filter(|t| t.len() == m_in);
    match tables {
        _ if rows_fresh && rows_given => {
            for (i, _) in pruned
                .unwrap_or(&[])
                .iter()
                .enumerate()
                .filter(|(_, p)| **p)
            {
                st.v[i] = T::lit(crate::qp::NO_BOUND);
            }
        }
        tab if pruned.is_some() => {
            let marks = (tab, pruned.unwrap_or(&[]));
            let no = T::lit(crate::qp::NO_BOUND);
            pruned_rows(rows.v_p, np, st.p, rows.v0, m_in, marks, no, st.v);
            if rows_given {
                pruned_rows(rows.wk_p, np, st.p, rows.wk0, m_in, marks, T::zero(), st.wz);
            }
        }
        Some(tab) => {
            paired(rows.v_p, np, st.p, rows.v0, m_in, tab, st.v);
            if rows_given {
                paired(rows.wk_p, np, st.p, rows.wk0, m_in, tab, st.wz);
            }
        }
        None => {
            affine(rows.v_p, st.p, rows.v0, m_in, np, st.v);
            if rows_given {
                affine(rows.wk_p, st.p, rows.wk0, m_in, np, st.wz);
            }
        }
    }
    affine(eqs.q_p, st.p, eqs.q0, dims.m_eq, np, st.q);

    // The warm start shifted by one stage: step k + 1's sequence starts as the tail of step
    // k's, so a bound active on u(i + 1) is first tried on u(i) (only for an active set of
    // bounds alone, on the least-distance path, where z is U).
    if stop.is_none() && data.prestab.is_none() && nz == data.horizon * data.nu {
        DenseSolver::<T>::shift_active_set(st.iwork, dims, data.nu);
    }
    let qp = DenseQp::from_validated(dims, data.cost.linv, eqs.g, rows.w);
    let mut solver = DenseSolver::new(qp, st.work, st.iwork, *settings)?;
    let bounds = dims.bounds.then(|| data.lb_ub());
    if rows_given && stop.is_none() {
        let qstep = with_bounds(QpStep::new(&[]).eq(st.q).ineq(st.v), bounds);
        if let Some(info) = solver.try_least_distance(&qstep, st.z_unc, st.wz, st.z)? {
            return Ok(info);
        }
    }
    fill_f(data, st.p, st.f, df);
    if let Some(stop) = stop {
        solver = solver.until(stop);
    }
    let qstep = with_bounds(QpStep::new(&st.f[..nz]).eq(st.q).ineq(st.v), bounds);
    let info = if rows_given {
        solver.finish_from_unconstrained_rows(&qstep, st.z_unc, st.wz, st.z)?
    } else {
        solver.solve_from_unconstrained(&qstep, st.z_unc, st.z)?
    };
    Ok(info)
}

/// F = F_p p + f0 (+ the preview shift's ΔF).
fn fill_f<T: Real>(data: &MpcData<'_, T>, p: &[T], f: &mut [T], df: Option<&[T]>) {
    let (cost, nz) = (&data.cost, data.dims.n);
    affine(cost.f_p, p, cost.f0.unwrap_or(&[]), nz, data.np, f);
    if let Some(df) = df {
        for (f, d) in f[..nz].iter_mut().zip(df) {
            *f += *d;
        }
    }
}

/// The step with the simple bounds, when the problem has them.
fn with_bounds<'a, T>(s: QpStep<'a, T>, bounds: Option<(&'a [T], &'a [T])>) -> QpStep<'a, T> {
    match bounds {
        Some((lb, ub)) => s.bounds(lb, ub),
        None => s,
    }
}

/// U from the solution (solved) or the unconstrained optimum (not solved, or the shortcut):
/// U = T_z z + T_p p, or the first N·m entries of z; a solved U without T_z is projected onto
/// the input bounds in the same pass.
fn write_sequence<T: Real>(
    data: &MpcData<'_, T>,
    st: &mut MpcState<'_, T>,
    solved: bool,
    shortcut: bool,
) {
    let (m, nz, np) = (data.nu, data.dims.n, data.np);
    let num = data.horizon * m;
    let src: &[T] = if solved && !shortcut { st.z } else { st.z_unc };
    let projected = solved && data.prestab.is_none() && m > 0;
    if projected && shortcut && data.dims.bounds {
        // The shortcut's z_unc already meets the simple bounds, which are the input bounds
        // (2.115) tiled over the horizon: the projection would be the identity.
        st.u_seq[..num].copy_from_slice(&src[..num]);
    } else if projected {
        for (chunk, zs) in st.u_seq[..num].chunks_exact_mut(m).zip(src.chunks_exact(m)) {
            let lim = &data.limits;
            for (((u, z), lo), hi) in chunk.iter_mut().zip(zs).zip(lim.u_min).zip(lim.u_max) {
                *u = z.max(*lo).min(*hi);
            }
        }
    } else if let Some(Prestabilisation { t_z, t_p }) = data.prestab {
        for i in 0..num {
            let mut s = T::zero();
            for (j, zj) in src[..nz].iter().enumerate() {
                s += t_z[i * nz + j] * *zj;
            }
            for j in 0..np {
                s += t_p[i * np + j] * st.p[j];
            }
            st.u_seq[i] = s;
        }
    } else {
        st.u_seq[..num].copy_from_slice(&src[..num]);
    }
}

/// The fallback sequence of a step that was not solved: every input clipped to its bounds,
/// the first also to its rate bounds (a non-finite entry replaced by the input reference).
fn fallback<T: Real>(data: &MpcData<'_, T>, st: &mut MpcState<'_, T>) {
    let (m, lim) = (data.nu, &data.limits);
    let rate = lim.rate.filter(|r| !r.du_min.is_empty());
    for k in 0..data.horizon {
        for j in 0..m {
            let mut u = st.u_seq[k * m + j];
            if !u.is_finite() {
                u = if st.u_ref.is_empty() {
                    T::zero()
                } else {
                    st.u_ref[j]
                };
            }
            if let Some(r) = rate
                && k == 0
                && *st.have_prev
            {
                u = u
                    .max(st.u_prev[j] + r.du_min[j])
                    .min(st.u_prev[j] + r.du_max[j]);
            }
            u = u.max(lim.u_min[j]).min(lim.u_max[j]);
            st.u_seq[k * m + j] = u;
        }
    }
}

/// Converts a compile-time `f64` table to `f32` (for the `f32` instance of the constants).
pub const fn cast_f32<const L: usize>(a: &[f64; L]) -> [f32; L] {
    let mut out = [0.0f32; L];
    let mut i = 0;
    while i < L {
        out[i] = a[i] as f32;
        i += 1;
    }
    out
}

/// The fixed data of a generated controller, for each float type it supports.
pub trait Tables<T: 'static> {
    /// The data, all in `'static` tables computed by the compiler.
    const DATA: MpcData<'static, T>;
}

/// Terminal ingredient of [`PlainSpec`].
#[derive(Debug, Clone, Copy)]
pub enum PlainTerminal<'a, T> {
    /// P from the discrete Riccati equation.
    Riccati,
    /// No terminal weight (the seed's indexing; state bounds on x(1..N−1)).
    None,
    /// A given P (n×n).
    Given(&'a [T]),
}

/// A plain MPC problem — (2.111)–(2.115) with input, state and output bounds, no references —
/// whose model is only known at run time (struct-field parameters): [`build_plain`] computes
/// its tables in the controller's constructor, with the same functions the compiler runs.
#[derive(Debug, Clone, Copy)]
pub struct PlainSpec<'a, T> {
    /// States n.
    pub nx: usize,
    /// Inputs m.
    pub nu: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Continuous A_c (n×n).
    pub a_c: &'a [T],
    /// Continuous B_c (n×m).
    pub b_c: &'a [T],
    /// Sample time of the zero-order hold.
    pub ts: T,
    /// State weight Q (n×n).
    pub q: &'a [T],
    /// Input weight R (m×m).
    pub r: &'a [T],
    /// Terminal ingredient.
    pub terminal: PlainTerminal<'a, T>,
    /// Output matrix C (ny×n) of the output bounds (empty: none).
    pub c: &'a [T],
    /// Outputs ny.
    pub ny: usize,
    /// State bounds (n each, or empty).
    pub x_min: &'a [T],
    /// Upper state bounds.
    pub x_max: &'a [T],
    /// Output bounds (ny each, or empty).
    pub y_min: &'a [T],
    /// Upper output bounds.
    pub y_max: &'a [T],
    /// Input bounds (m each; ±1e30 = none).
    pub u_min: &'a [T],
    /// Upper input bounds.
    pub u_max: &'a [T],
}

/// The tables [`build_plain`] fills (sizes as in [`MpcData`] with np = n).
#[derive(Debug)]
pub struct PlainTables<'a, T> {
    /// Discrete A (n×n).
    pub a: &'a mut [T],
    /// Discrete B (n×m).
    pub b: &'a mut [T],
    /// Terminal weight used (n×n; zero without one).
    pub p: &'a mut [T],
    /// H (nz×nz), nz = N·m.
    pub h: &'a mut [T],
    /// L⁻¹ with H = LLᵀ.
    pub linv: &'a mut [T],
    /// F_x (nz×n).
    pub f_p: &'a mut [T],
    /// K = −H⁻¹F_x (nz×n).
    pub k_p: &'a mut [T],
    /// W (m_in×nz).
    pub w: &'a mut [T],
    /// W K (m_in×n).
    pub wk_p: &'a mut [T],
    /// v_p (m_in×n).
    pub v_p: &'a mut [T],
    /// v0 (m_in).
    pub v0: &'a mut [T],
    /// Simple bounds on U (nz each).
    pub lb: &'a mut [T],
    /// Upper simple bounds.
    pub ub: &'a mut [T],
}

/// Workspace length of [`build_plain`].
pub const fn plain_work_len(n: usize, m: usize, horizon: usize) -> usize {
    let nn = horizon * n;
    let nm = horizon * m;
    let zw = crate::zoh::zoh_work_len(n, m);
    let dw = crate::riccati::dare_work_len(n, m);
    let cw = crate::condense::cost_work_len(n, m, horizon);
    let big = if zw > dw { zw } else { dw };
    let big = if big > cw { big } else { cw };
    let big = if big > nm * n { big } else { nm * n };
    nn * n + nn * nm + big + m * n + n * n
}

/// Number of inequality rows of a [`PlainSpec`]: finite state and output bounds at each stage.
pub fn plain_rows<T: Real>(spec: &PlainSpec<'_, T>) -> usize {
    let stages = match spec.terminal {
        PlainTerminal::None => spec.horizon.saturating_sub(1),
        _ => spec.horizon,
    };
    crate::condense::count_bound_rows(spec.x_min, spec.x_max, stages)
        + crate::condense::count_bound_rows(spec.y_min, spec.y_max, stages)
}

/// Computes the tables of a plain MPC at run time: ZOH, terminal weight, condensing
/// (2.128)–(2.136), state/output bound rows (2.118), the factor of H and K = −H⁻¹F_x.
/// Errors (as [`MpcError::Setup`]) when the model is not finite, the Riccati equation has no
/// stabilising solution, or H is not positive definite for these parameters.
pub fn build_plain<T: Real>(
    spec: &PlainSpec<'_, T>,
    out: &mut PlainTables<'_, T>,
    work: &mut [T],
) -> Result<(), MpcError> {
    use crate::{condense, qp, riccati, zoh};
    let (n, m, nh) = (spec.nx, spec.nu, spec.horizon);
    let (nn, nm) = (nh * n, nh * m);
    if work.len() < plain_work_len(n, m, nh) || spec.u_min.len() != m || spec.u_max.len() != m {
        return Err(SetupError::WorkspaceSize.into());
    }
    let (sx, rest) = work.split_at_mut(nn * n);
    let (su, rest) = rest.split_at_mut(nn * nm);
    let (scratch, rest) = rest.split_at_mut(rest.len() - m * n - n * n);
    let (kq, rest) = rest.split_at_mut(m * n);
    let (pw, _) = rest.split_at_mut(n * n);
    zoh::zoh(spec.a_c, spec.b_c, n, m, spec.ts, out.a, out.b, scratch)
        .map_err(|_| SetupError::ZeroOrderHold)?;
    let p: Option<&[T]> = match spec.terminal {
        PlainTerminal::Riccati => {
            riccati::dare(out.a, out.b, spec.q, spec.r, n, m, pw, kq, scratch)
                .map_err(|_| SetupError::Riccati)?;
            Some(&pw[..])
        }
        PlainTerminal::None => None,
        PlainTerminal::Given(p) => Some(p),
    };
    match p {
        Some(p) => out.p[..n * n].copy_from_slice(&p[..n * n]),
        None => out.p.iter_mut().for_each(|v| *v = T::zero()),
    }
    condense::prediction(out.a, out.b, n, m, nh, sx, su).map_err(|_| SetupError::Prediction)?;
    condense::cost(
        sx, su, spec.q, spec.r, None, p, n, m, nh, out.h, out.f_p, scratch,
    )
    .map_err(|_| SetupError::Condensing)?;
    // Bound rows: states (C = I), then outputs.
    let stages = match spec.terminal {
        PlainTerminal::None => nh.saturating_sub(1),
        _ => nh,
    };
    let mut r = 0;
    if !spec.x_min.is_empty() {
        let eye = &mut scratch[..n * n];
        for i in 0..n {
            for j in 0..n {
                eye[i * n + j] = if i == j { T::one() } else { T::zero() };
            }
        }
        let rows = condense::count_bound_rows(spec.x_min, spec.x_max, stages);
        r += condense::bound_rows(
            sx,
            su,
            eye,
            None,
            spec.x_min,
            spec.x_max,
            n,
            n,
            m,
            nh,
            1,
            stages,
            &mut out.w[..rows * nm],
            &mut out.v0[..rows],
            &mut out.v_p[..rows * n],
        )
        .map_err(|_| SetupError::StateRows)?;
    }
    if !spec.y_min.is_empty() {
        let rows = condense::count_bound_rows(spec.y_min, spec.y_max, stages);
        let got = condense::bound_rows(
            sx,
            su,
            spec.c,
            None,
            spec.y_min,
            spec.y_max,
            spec.ny,
            n,
            m,
            nh,
            1,
            stages,
            &mut out.w[r * nm..(r + rows) * nm],
            &mut out.v0[r..r + rows],
            &mut out.v_p[r * n..(r + rows) * n],
        )
        .map_err(|_| SetupError::OutputRows)?;
        r += got;
    }
    let m_in = r;
    qp::dense::inverse_factor(&out.h[..nm * nm], nm, &mut out.linv[..nm * nm]).map_err(
        |e| match e {
            qp::QpError::NotPositiveDefinite => SetupError::NotPositiveDefinite,
            qp::QpError::NotSymmetric => SetupError::NotSymmetric,
            _ => SetupError::NotFactorable,
        },
    )?;
    // K = −H⁻¹F_x and W K, by the compiler's own routine.
    condense::unconstrained_map(
        &out.linv[..nm * nm],
        &out.f_p[..nm * n],
        nm,
        n,
        Some((&out.w[..m_in * nm], m_in, &mut out.wk_p[..m_in * n])),
        &mut out.k_p[..nm * n],
        &mut scratch[..nm * n],
    )
    .map_err(|_| SetupError::NonFiniteTables)?;
    for k in 0..nh {
        for j in 0..m {
            out.lb[k * m + j] = spec.u_min[j];
            out.ub[k * m + j] = spec.u_max[j];
        }
    }
    let all = out.h.iter().chain(out.k_p.iter()).chain(out.wk_p.iter());
    if all.into_iter().any(|v| !v.is_finite()) {
        return Err(SetupError::NonFiniteTables.into());
    }
    Ok(())
}
