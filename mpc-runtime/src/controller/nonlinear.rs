//! Nonlinear MPC by sequential quadratic programming (`#[nonlinear_mpc]`).
//!
//! The problem, exactly as the documentation states it:
//!
//! ```text
//! min Σ_{k=0}^{N−1} [(x_k − x_r)ᵀQ(x_k − x_r) + (u_k − u_r)ᵀR(u_k − u_r)] + (x_N − x_r)ᵀP(x_N − x_r)
//! s.t. x_0 = x(t), x_{k+1} = Φ(x_k, u_k)   (explicit RK4 of ẋ = f(x) + g(x)u over T_s, M substeps, u held)
//!      u_min ≤ u_k ≤ u_max,  x_min ≤ x_k ≤ x_max for k = 1..N (soft optional),
//!      du_min ≤ u_k − u_{k−1} ≤ du_max for k = 0..N−1 (u_{−1}: the input applied last; optional)
//! ```
//!
//! Soft state bounds ([`NmpcDims::soft`]) give each bound row b one slack ε_b ≥ 0 shared by the
//! stages, `s·x_k,i − s·bound ≤ ε_b`, and add Σ_b (ρ ε_b + w ε_b²) to the objective: an exact
//! penalty (the hard optimum whenever it exists and ρ exceeds its multipliers), and a solution
//! at every x(t).
//!
//! Single shooting: the decision vector is U = (u_0, …, u_{N−1}); the states are the simulation
//! x_k(U, x_0). One SQP iteration with the Gauss–Newton Hessian linearises around the current
//! guess (Ū, x̄_0) — x̄_k = simulation, A_k = ∂Φ/∂x, B_k = ∂Φ/∂u along it, differentiated exactly
//! through the RK4 stages by the chain rule on the model's Jacobians (see [`phi`]) — and
//! condenses at run time: x_k ≈ x̄_k + G_k ΔU + E_k Δx_0 with G, E products of A_k, B_k, so that
//!
//! ```text
//! min ½ ΔUᵀHΔU + (F_0 + F_x Δx_0)ᵀΔU,   H = Σ_k G_kᵀQ_kG_k + diag(R),  Q_N = P
//! s.t. u_min − Ū ≤ ΔU ≤ u_max − Ū,  s·(x̄_k + G_kΔU + E_kΔx_0)_i ≤ s·b   (one row per finite state bound)
//!      s·(ΔU_k − ΔU_{k−1})_j ≤ s·b − s·(Ū_k − Ū_{k−1})_j                  (one row per finite rate limit)
//! ```
//!
//! (with soft bounds the slacks join ΔU in the QP: −ε_b on the left of each state row, ε ≥ 0,
//! ½wε² + ½ρε in the objective; rate rows of stage 0 refer to u_{−1} and are absent while it is
//! unknown). The guess Ū is made rate-feasible before each linearisation, so every returned
//! input — also after a failed QP — meets the rate limits.
//!
//! is the dense QP solved by the embedded dual active-set solver (its factorisation H = LLᵀ
//! now runs on line, in the preparation phase).
//!
//! Real-time iterations (Diehl 2005): [`Nmpc::prepare`] shifts the previous solution as the
//! initial guess, predicts x̄_0 = Φ(x(t−1), u(t−1)), linearises, condenses and factors — all
//! before x(t) is known; [`Nmpc::feedback`] then only forms F and the right-hand sides for
//! Δx_0 = x(t) − x̄_0 and solves the QP: one iteration per sample. [`Nmpc::solve`] iterates
//! to convergence (‖ΔU‖∞ ≤ tolerance) with a backtracking line search on the ℓ1 merit
//! ½J + ρ·Σ violations. Everything runs on caller-provided slices: no heap.

// Index loops over several row-major arrays at once read as the formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::Real;
use crate::qp::dense::{self, DenseQp, DenseSolver};
use crate::qp::{QpDims, QpError, QpSettings, QpSolver, QpStatus, QpStep};

/// The model's continuous dynamics F(x, u) = f(x) + g(x)u and its exact Jacobians, as emitted
/// straight-line code (slices: `x` nx, `u` nu, `f` nx, `jx` nx×nx and `ju` nx×nu row-major).
pub trait NmpcModel<T> {
    /// F(x, u).
    fn rhs(&self, x: &[T], u: &[T], f: &mut [T]);
    /// F(x, u), ∂F/∂x and ∂F/∂u.
    fn rhs_jac(&self, x: &[T], u: &[T], f: &mut [T], jx: &mut [T], ju: &mut [T]);
}

/// The sizes of a nonlinear MPC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct NmpcDims {
    /// States n.
    pub nx: usize,
    /// Inputs m.
    pub nu: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Finite state bounds per stage (rows of W per stage).
    pub nb: usize,
    /// Finite input-rate bounds per stage (rows of W per stage, after the state-bound rows).
    pub nr: usize,
    /// Soft state bounds: one slack per state-bound row (shared by the N stages).
    pub soft: bool,
}

impl NmpcDims {
    /// nv = N·m.
    pub const fn nv(&self) -> usize {
        self.horizon * self.nu
    }
    /// Slacks ns: nb with soft state bounds, else 0.
    pub const fn ns(&self) -> usize {
        if self.soft { self.nb } else { 0 }
    }
    /// The QP's variables nz = nv + ns (ΔU, then the slacks).
    pub const fn nz(&self) -> usize {
        self.nv() + self.ns()
    }
    /// Inequality rows N·(nb + nr).
    pub const fn m_in(&self) -> usize {
        self.horizon * (self.nb + self.nr)
    }
    /// The condensed QP's sizes: nz variables, simple bounds, N·(nb + nr) rows.
    pub const fn qp(&self) -> QpDims {
        QpDims::new(self.nz()).with_ineq(self.m_in()).with_bounds()
    }
}

/// Length of the RK4 scratch of [`phi`]: x, k, the stage point, the accumulator (4 nx), the
/// Jacobians (nx² + nx·nu), S, its stage copy, its accumulator and D (4 nx(nx+nu)).
pub const fn phi_work_len(nx: usize, nu: usize) -> usize {
    4 * nx + nx * nx + nx * nu + 4 * nx * (nx + nu)
}

/// The parts of the `T` workspace, in order, with their lengths.
const fn part_lens(d: NmpcDims) -> [usize; 19] {
    let (nx, nu, n, nv, mi) = (d.nx, d.nu, d.horizon, d.nv(), d.m_in());
    let nz = d.nz();
    [
        nv,                      // 0 Ū
        (n + 1) * nx,            // 1 x̄_0..x̄_N
        n * nx * nx,             // 2 A_k
        n * nx * nu,             // 3 B_k
        n * nx * nv,             // 4 G_k (row (k−1)nx + i)
        n * nx * nx,             // 5 E_k
        nz * nz,                 // 6 H
        nz * nz,                 // 7 L⁻¹
        nz,                      // 8 F_0
        nz * nx,                 // 9 F_x
        mi * nz,                 // 10 W
        mi,                      // 11 v_0
        mi * nx,                 // 12 v_x
        4 * nz + mi,             // 13 F, lb, ub, (ΔU, ε), v
        nv + (n + 1) * nx,       // 14 line search: U trial, x trial
        phi_work_len(nx, nu),    // 15 RK4 scratch
        dense::work_len(d.qp()), // 16 QP workspace
        nu,                      // 17 the input applied last
        nx,                      // 18 spare (x(t))
    ]
}

/// Length of the `T` workspace of a nonlinear MPC with sizes `d`.
pub const fn work_len(d: NmpcDims) -> usize {
    let p = part_lens(d);
    let mut s = 0;
    let mut i = 0;
    while i < p.len() {
        s += p[i];
        i += 1;
    }
    s
}

/// Length of the `usize` workspace (the QP solver's).
pub const fn iwork_len(d: NmpcDims) -> usize {
    dense::iwork_len(d.qp())
}

/// Iteration settings, with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmpcSettings<T> {
    /// Iteration limit of [`Nmpc::solve`] (default 100).
    pub sqp_iterations: u32,
    /// Convergence: ‖ΔU‖∞ ≤ `tolerance`·(1 + ‖U‖∞) (default 1e-10 for f64, 1e-5 for f32).
    pub tolerance: T,
    /// Feasibility of the state bounds accepted at convergence (default 1e-8 for f64, 1e-4 f32).
    pub tol_feas: T,
    /// Backtracking halvings of the line search before it fails (default 30).
    pub line_search_steps: u32,
    /// The QP solver's settings.
    pub qp: QpSettings<T>,
}

impl<T: Real> Default for NmpcSettings<T> {
    fn default() -> Self {
        let single = T::epsilon() > T::lit(1e-10);
        Self {
            sqp_iterations: 100,
            tolerance: T::lit(if single { 1e-5 } else { 1e-10 }),
            tol_feas: T::lit(if single { 1e-4 } else { 1e-8 }),
            line_search_steps: 30,
            qp: QpSettings::dense(),
        }
    }
}

/// The fixed data (weights, bounds, references), row-major.
#[derive(Debug, Clone, Copy)]
pub struct NmpcData<'a, T> {
    /// Sizes.
    pub dims: NmpcDims,
    /// Sample time T_s.
    pub ts: T,
    /// RK4 substeps M per sample.
    pub substeps: usize,
    /// diag Q (nx).
    pub q: &'a [T],
    /// diag R (nu).
    pub r: &'a [T],
    /// P (nx × nx).
    pub p: &'a [T],
    /// x_r (nx).
    pub x_ref: &'a [T],
    /// u_r (nu).
    pub u_ref: &'a [T],
    /// u_min (nu; ≤ −1e30: none).
    pub u_min: &'a [T],
    /// u_max (nu; ≥ 1e30: none).
    pub u_max: &'a [T],
    /// State-bound rows of one stage: the state's index.
    pub xb_index: &'a [usize],
    /// State-bound rows: +1 upper, −1 lower.
    pub xb_sign: &'a [T],
    /// State-bound rows: s·bound (row s·x_i ≤ s·bound).
    pub xb_bound: &'a [T],
    /// Input-rate limits on u_k − u_{k−1} (nu; ≤ −1e30: none; u_{−1} is the input applied
    /// last). One row per finite entry of `du_max`, then of `du_min`, per input, per stage.
    pub du_min: &'a [T],
    /// See `du_min` (nu; ≥ 1e30: none).
    pub du_max: &'a [T],
    /// Soft state bounds ([`NmpcDims::soft`]): the penalty ρ and the weight w of each slack ε
    /// in the objective J + Σ_b (ρ ε_b + w ε_b²).
    pub soft: [T; 2],
    /// Settings.
    pub settings: NmpcSettings<T>,
}

/// The outcome of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmpcStatus {
    /// [`Nmpc::solve`]: ‖ΔU‖∞ below the tolerance, and every constraint met (state bounds to
    /// `tol_feas`): a KKT point of the NLP.
    Converged,
    /// [`Nmpc::feedback`]: the real-time iteration's QP was solved (u bounds hold exactly; the
    /// state bounds hold for the linearisation, not necessarily for the nonlinear model).
    Iterated,
    /// The QP was not solved (infeasible linearised state bounds, iteration limit, numerical
    /// breakdown); the input is the previous guess's first input (within the input limits).
    QpFailed(QpStatus),
    /// [`Nmpc::solve`]: the SQP iteration limit was reached first.
    IterationLimit,
    /// [`Nmpc::solve`]: no step length decreased the merit function.
    LineSearchFailed,
    /// [`Nmpc::solve`]: converged, but a state bound is violated beyond `tol_feas` (a locally
    /// infeasible problem).
    Infeasible,
}

impl NmpcStatus {
    /// True for [`NmpcStatus::Converged`] and [`NmpcStatus::Iterated`].
    pub const fn is_ok(self) -> bool {
        matches!(self, NmpcStatus::Converged | NmpcStatus::Iterated)
    }
}

/// Faults reported before anything is applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NmpcError {
    /// An entry of the measured state is not finite (its index).
    NonFiniteState(usize),
    /// The model gave a non-finite value or Jacobian along the trajectory (at stage k).
    NonFiniteModel(usize),
    /// A reference entry is not finite.
    NonFiniteReference(usize),
    /// The Gauss–Newton Hessian could not be factored (non-finite or not positive definite).
    Hessian(QpError),
    /// Misuse of the QP interface (a bug in the generated code).
    Qp(QpError),
}

impl core::fmt::Display for NmpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            NmpcError::NonFiniteState(i) => write!(f, "state entry {i} is not finite"),
            NmpcError::NonFiniteModel(k) => {
                write!(
                    f,
                    "the model is not finite along the prediction at stage {k}"
                )
            }
            NmpcError::NonFiniteReference(i) => write!(f, "reference entry {i} is not finite"),
            NmpcError::Hessian(e) => write!(f, "the Gauss–Newton Hessian: {e}"),
            NmpcError::Qp(e) => write!(f, "QP interface misuse: {e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for NmpcError {}

/// What a step returns besides the input (written to the caller's slice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmpcInfo<T> {
    /// The outcome.
    pub status: NmpcStatus,
    /// SQP iterations done.
    pub sqp_iterations: u32,
    /// QP iterations of the last QP.
    pub qp_iterations: u32,
    /// The NLP cost J of the returned sequence from x(t) ([`Nmpc::solve`] only; the real-time
    /// feedback phase does not spend a simulation on it: [`Nmpc::cost`]).
    pub cost: Option<T>,
    /// Soft state bounds: the largest slack ε_b (the QP's in the real-time iteration, that of
    /// the simulated trajectory in [`Nmpc::solve`]); 0 without soft bounds.
    pub max_slack: T,
}

/// What the emitted controller's step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmpcStep<T, const NU: usize> {
    /// The input to apply now (always within [u_min, u_max]).
    pub u: [T; NU],
    /// Status and counts.
    pub info: NmpcInfo<T>,
}

/// The small state kept between calls.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NmpcMem<T> {
    /// The QP data of the current linearisation are in the workspace.
    pub prepared: bool,
    /// Ū and the applied input hold a previous solution (for the shift).
    pub have_guess: bool,
    /// The input applied last u_{−1} is known (the rate bounds of stage 0 apply).
    pub have_prev: bool,
    /// The ℓ1 penalty of the merit function.
    pub rho: T,
    /// [`Nmpc::solve`] below the merit's rounding floor: the damping of the Gauss–Newton step
    /// (halved whenever the step stops contracting) and the last step's norm.
    pub damping: T,
    /// See `damping`.
    pub last_step: T,
}

/// Explicit RK4 over `ts` with `substeps` equal substeps, u held: x⁺ = Φ(x, u), and when
/// `sens` is given (A = ∂Φ/∂x nx×nx, B = ∂Φ/∂u nx×nu) its exact derivatives, by forward
/// differentiation of every stage: with S = ∂x/∂(x_0, u) = [S_x S_u] (S = [I 0] at the start),
/// stage i at p_i = x + c_i h k_{i−1} has D_i = J_x(p_i)(S + c_i h D_{i−1}) + [0 J_u(p_i)], and
/// S⁺ = S + h/6 (D_1 + 2D_2 + 2D_3 + D_4). Returns false when a value is not finite.
#[allow(clippy::too_many_arguments)]
pub fn phi<T: Real, M: NmpcModel<T> + ?Sized>(
    model: &M,
    x: &[T],
    u: &[T],
    ts: T,
    substeps: usize,
    out: &mut [T],
    mut sens: Option<(&mut [T], &mut [T])>,
    work: &mut [T],
) -> bool {
    let (nx, nu) = (x.len(), u.len());
    let nc = nx + nu;
    let (xc, rest) = work.split_at_mut(nx);
    let (k, rest) = rest.split_at_mut(nx);
    let (p, rest) = rest.split_at_mut(nx);
    let (acc, rest) = rest.split_at_mut(nx);
    let (jx, rest) = rest.split_at_mut(nx * nx);
    let (ju, rest) = rest.split_at_mut(nx * nu);
    let (s, rest) = rest.split_at_mut(nx * nc);
    let (sp, rest) = rest.split_at_mut(nx * nc);
    let (sacc, rest) = rest.split_at_mut(nx * nc);
    let d = &mut rest[..nx * nc];
    let with = sens.is_some();
    xc.copy_from_slice(x);
    if with {
        for (i, row) in s.chunks_exact_mut(nc).enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j { T::one() } else { T::zero() };
            }
        }
    }
    let h = ts / T::lit(substeps.max(1) as f64);
    let half = T::lit(0.5);
    let (c, w) = ([T::zero(), half, half, T::one()], [1.0, 2.0, 2.0, 1.0]);
    for _ in 0..substeps.max(1) {
        acc.fill(T::zero());
        if with {
            sacc.fill(T::zero());
        }
        for st in 0..4 {
            // Stage point p = x + c h k_prev, S_p = S + c h D_prev (k, D of the previous stage).
            let ch = c[st] * h;
            for i in 0..nx {
                p[i] = xc[i] + if st == 0 { T::zero() } else { ch * k[i] };
            }
            if with {
                for i in 0..nx * nc {
                    sp[i] = s[i] + if st == 0 { T::zero() } else { ch * d[i] };
                }
                model.rhs_jac(p, u, k, jx, ju);
                // D = J_x S_p + [0 J_u].
                for i in 0..nx {
                    for j in 0..nc {
                        let mut v = if j >= nx {
                            ju[i * nu + j - nx]
                        } else {
                            T::zero()
                        };
                        for l in 0..nx {
                            v += jx[i * nx + l] * sp[l * nc + j];
                        }
                        d[i * nc + j] = v;
                    }
                }
                let wt = T::lit(w[st]);
                for i in 0..nx * nc {
                    sacc[i] += wt * d[i];
                }
            } else {
                model.rhs(p, u, k);
            }
            let wt = T::lit(w[st]);
            for i in 0..nx {
                acc[i] += wt * k[i];
            }
        }
        let h6 = h / T::lit(6.0);
        for i in 0..nx {
            xc[i] += h6 * acc[i];
        }
        if with {
            for i in 0..nx * nc {
                s[i] += h6 * sacc[i];
            }
        }
    }
    out.copy_from_slice(xc);
    let mut finite = xc.iter().all(|v| v.is_finite());
    if let Some((a, b)) = sens.as_mut() {
        for i in 0..nx {
            for j in 0..nx {
                a[i * nx + j] = s[i * nc + j];
            }
            for j in 0..nu {
                b[i * nu + j] = s[i * nc + nx + j];
            }
        }
        finite &= s.iter().all(|v| v.is_finite());
    }
    finite
}

/// The workspace split into its parts.
struct Parts<'w, T> {
    u: &'w mut [T],
    x: &'w mut [T],
    a: &'w mut [T],
    b: &'w mut [T],
    g: &'w mut [T],
    e: &'w mut [T],
    h: &'w mut [T],
    linv: &'w mut [T],
    f0: &'w mut [T],
    fx: &'w mut [T],
    w: &'w mut [T],
    v0: &'w mut [T],
    vx: &'w mut [T],
    step: &'w mut [T],
    trial: &'w mut [T],
    rk: &'w mut [T],
    qp: &'w mut [T],
    u_last: &'w mut [T],
}

fn split<T>(d: NmpcDims, mut work: &mut [T]) -> Parts<'_, T> {
    let lens = part_lens(d);
    let mut take = |i: usize| {
        let (a, b) = core::mem::take(&mut work).split_at_mut(lens[i]);
        work = b;
        a
    };
    Parts {
        u: take(0),
        x: take(1),
        a: take(2),
        b: take(3),
        g: take(4),
        e: take(5),
        h: take(6),
        linv: take(7),
        f0: take(8),
        fx: take(9),
        w: take(10),
        v0: take(11),
        vx: take(12),
        step: take(13),
        trial: take(14),
        rk: take(15),
        qp: take(16),
        u_last: take(17),
    }
}

/// A nonlinear MPC bound to its model, data and workspaces (cheap to build per call).
pub struct Nmpc<'a, T, M: ?Sized> {
    /// The model.
    pub model: &'a M,
    /// The fixed data.
    pub data: NmpcData<'a, T>,
    /// `T` workspace of [`work_len`].
    pub work: &'a mut [T],
    /// `usize` workspace of [`iwork_len`].
    pub iwork: &'a mut [usize],
    /// State between calls.
    pub mem: &'a mut NmpcMem<T>,
}

/// Clamps `v` into [lo, hi] (a "none" bound does nothing).
fn clamp<T: Real>(v: T, lo: T, hi: T) -> T {
    let v = if crate::qp::no_lower(lo) {
        v
    } else {
        v.max(lo)
    };
    if crate::qp::no_upper(hi) {
        v
    } else {
        v.min(hi)
    }
}

impl<T: Real, M: NmpcModel<T> + ?Sized> Nmpc<'_, T, M> {
    /// Checks the sizes of every slice (the emitted code's constants make this a formality).
    pub fn check(&self) -> Result<(), NmpcError> {
        let d = &self.data;
        let (nx, nu) = (d.dims.nx, d.dims.nu);
        let bad = |what: &'static str, got: usize, expected: usize| {
            crate::qp::check_len(what, got, expected).map_err(NmpcError::Qp)
        };
        bad("q", d.q.len(), nx)?;
        bad("r", d.r.len(), nu)?;
        bad("p", d.p.len(), nx * nx)?;
        bad("x_ref", d.x_ref.len(), nx)?;
        bad("u_ref", d.u_ref.len(), nu)?;
        bad("u_min", d.u_min.len(), nu)?;
        bad("u_max", d.u_max.len(), nu)?;
        bad("xb_index", d.xb_index.len(), d.dims.nb)?;
        bad("xb_sign", d.xb_sign.len(), d.dims.nb)?;
        bad("xb_bound", d.xb_bound.len(), d.dims.nb)?;
        bad("du_min", d.du_min.len(), nu)?;
        bad("du_max", d.du_max.len(), nu)?;
        bad("rate rows", rate_rows(d).count(), d.dims.nr)?;
        bad("work", self.work.len(), work_len(d.dims))?;
        bad("iwork", self.iwork.len(), iwork_len(d.dims))?;
        if d.xb_index.iter().any(|&i| i >= nx) {
            return Err(NmpcError::Qp(QpError::InvalidSettings("state-bound index")));
        }
        Ok(())
    }

    /// The current guess Ū (N·m).
    pub fn u_seq(&self) -> &[T] {
        &self.work[..self.data.dims.nv()]
    }

    /// The predicted trajectory x̄_0..x̄_N of the current guess ((N+1)·n).
    pub fn x_seq(&self) -> &[T] {
        let d = self.data.dims;
        &self.work[d.nv()..d.nv() + (d.horizon + 1) * d.nx]
    }

    /// Sets the guess Ū to u_r clamped into the limits (a cold start).
    pub fn cold_start(&mut self) {
        let d = self.data;
        let p = split(d.dims, self.work);
        for (k, uk) in p.u.chunks_exact_mut(d.dims.nu).enumerate() {
            let _ = k;
            for j in 0..d.dims.nu {
                uk[j] = clamp(d.u_ref[j], d.u_min[j], d.u_max[j]);
            }
        }
        self.mem.have_guess = false;
        self.mem.prepared = false;
    }

    /// A cold start that also forgets the input applied last (stage 0's rate bounds are then
    /// absent until an input is applied or [`Nmpc::set_previous_input`] is called).
    pub fn reset(&mut self) {
        self.cold_start();
        self.mem.have_prev = false;
    }

    /// Declares u_{−1}, the input applied last (clamped into the input limits), to which the
    /// rate bounds of stage 0 refer; the next step re-linearises.
    pub fn set_previous_input(&mut self, u_prev: &[T]) -> Result<(), NmpcError> {
        let d = self.data;
        crate::qp::check_len("u_prev", u_prev.len(), d.dims.nu).map_err(NmpcError::Qp)?;
        if let Some(i) = u_prev.iter().position(|v| !v.is_finite()) {
            return Err(NmpcError::NonFiniteReference(i));
        }
        let p = split(d.dims, self.work);
        for j in 0..d.dims.nu {
            p.u_last[j] = clamp(u_prev[j], d.u_min[j], d.u_max[j]);
        }
        self.mem.have_prev = true;
        self.mem.prepared = false;
        Ok(())
    }

    /// Makes Ū meet the rate bounds (from u_{−1} when known) by clamping stage after stage
    /// into [u_{k−1} + du_min, u_{k−1} + du_max] ∩ [u_min, u_max] (never empty: u_{k−1} is
    /// within the limits and du_min ≤ 0 ≤ du_max). A feasible Ū is left as it is.
    fn project_rates(&mut self) {
        let dat = self.data;
        let d = dat.dims;
        if d.nr == 0 {
            return;
        }
        let nu = d.nu;
        let have_prev = self.mem.have_prev;
        let p = split(d, self.work);
        for i in 0..d.nv() {
            let j = i % nu;
            let prev = if i >= nu {
                p.u[i - nu]
            } else if have_prev {
                p.u_last[j]
            } else {
                continue;
            };
            let lo = if crate::qp::no_lower(dat.du_min[j]) {
                dat.du_min[j]
            } else {
                prev + dat.du_min[j]
            };
            let hi = if crate::qp::no_upper(dat.du_max[j]) {
                dat.du_max[j]
            } else {
                prev + dat.du_max[j]
            };
            p.u[i] = clamp(clamp(p.u[i], lo, hi), dat.u_min[j], dat.u_max[j]);
        }
    }

    /// Preparation phase of a real-time iteration, before x(t) is known: shift the previous
    /// solution by one stage (the last input repeated), predict x̄_0 = x̄_1 of the previous
    /// trajectory (Φ of the last measurement under the input applied), then linearise,
    /// condense and factor around (Ū, x̄_0). Without a previous solution it only marks the
    /// guess as unprepared (the feedback phase then prepares at x(t) itself).
    pub fn prepare(&mut self) -> Result<(), NmpcError> {
        self.check()?;
        if !self.mem.have_guess {
            self.mem.prepared = false;
            return Ok(());
        }
        let d = self.data.dims;
        let (nu, nx, nv) = (d.nu, d.nx, d.nv());
        {
            let p = split(d, self.work);
            p.u.copy_within(nu..nv, 0);
            // The last stage keeps its input (now repeated). x̄_0 = Φ(x(t−1), u(t−1)).
            let (x0, x1) = p.x[..2 * nx].split_at_mut(nx);
            let (ts, m) = (self.data.ts, self.data.substeps);
            if !phi(self.model, x0, p.u_last, ts, m, x1, None, p.rk) {
                self.mem.have_guess = false;
                return Err(NmpcError::NonFiniteModel(0));
            }
            p.x.copy_within(nx..2 * nx, 0);
        }
        self.linearize()?;
        self.mem.prepared = true;
        Ok(())
    }

    /// Simulates from x̄_0 under Ū (made rate-feasible first), the sensitivities, then
    /// condenses into H (factored), F_0, F_x, W, v_0, v_x.
    fn linearize(&mut self) -> Result<(), NmpcError> {
        self.project_rates();
        let have_prev = self.mem.have_prev;
        let dat = self.data;
        let d = dat.dims;
        let (nx, nu, n) = (d.nx, d.nu, d.horizon);
        let p = split(d, self.work);
        for k in 0..n {
            let (xk, xn) = p.x[k * nx..(k + 2) * nx].split_at_mut(nx);
            let sens = (
                &mut p.a[k * nx * nx..(k + 1) * nx * nx],
                &mut p.b[k * nx * nu..(k + 1) * nx * nu],
            );
            let uk = &p.u[k * nu..(k + 1) * nu];
            if !phi(
                self.model,
                xk,
                uk,
                dat.ts,
                dat.substeps,
                xn,
                Some(sens),
                p.rk,
            ) {
                return Err(NmpcError::NonFiniteModel(k));
            }
        }
        condense(&dat, &p.a[..], &p.b[..], p.g, p.e);
        hessian(&dat, p.g, p.e, &p.x[..], &p.u[..], p.h, p.f0, p.fx);
        symmetrize(p.h, d.nz());
        p.w.fill(T::zero());
        state_rows(&dat, p.g, p.e, &p.x[..], p.w, p.v0, p.vx);
        let prev = if have_prev { Some(&p.u_last[..]) } else { None };
        rate_rows_fill(&dat, &p.u[..], prev, p.w, p.v0, p.vx);
        p.linv.fill(T::zero());
        dense::inverse_factor(p.h, d.nz(), p.linv).map_err(NmpcError::Hessian)?;
        // New H: the solver's kept active set and factors belong to the old one.
        self.iwork.fill(0);
        Ok(())
    }

    /// Feedback phase: with x(t) measured, Δx_0 = x(t) − x̄_0 gives F and the right-hand
    /// sides; the QP is solved, Ū updated by the full step, u_0 written to `u`. Prepares at
    /// x(t) itself when [`Nmpc::prepare`] had nothing to shift (the first call).
    pub fn feedback(&mut self, x0: &[T], u: &mut [T]) -> Result<NmpcInfo<T>, NmpcError> {
        self.check()?;
        let d = self.data.dims;
        if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
            return Err(NmpcError::NonFiniteState(i));
        }
        crate::qp::check_len("x0", x0.len(), d.nx).map_err(NmpcError::Qp)?;
        crate::qp::check_len("u", u.len(), d.nu).map_err(NmpcError::Qp)?;
        if !self.mem.prepared {
            if !self.mem.have_guess {
                self.cold_start();
            }
            split(d, self.work).x[..d.nx].copy_from_slice(x0);
            self.linearize()?;
        }
        self.mem.prepared = false;
        let (status, qp_iterations) = self.qp_step(x0)?;
        let p = split(d, self.work);
        let mut max_slack = T::zero();
        if let NmpcStatus::Iterated = status {
            let z = &p.step[3 * d.nz()..4 * d.nz()];
            let (dz, eps) = z.split_at(d.nv());
            max_slack = eps.iter().fold(T::zero(), |m, e| m.max(*e));
            for i in 0..d.nv() {
                p.u[i] = clamp(
                    p.u[i] + dz[i],
                    self.data.u_min[i % d.nu],
                    self.data.u_max[i % d.nu],
                );
            }
        }
        u.copy_from_slice(&p.u[..d.nu]);
        p.u_last.copy_from_slice(u);
        // The next preparation predicts x̄_0 = Φ(x(t), u_0) from these.
        p.x[..d.nx].copy_from_slice(x0);
        self.mem.have_guess = true;
        self.mem.have_prev = true;
        Ok(NmpcInfo {
            status,
            sqp_iterations: 1,
            qp_iterations,
            cost: None,
            max_slack,
        })
    }

    /// The QP of the prepared linearisation at x(t): ΔU into the step part of the workspace.
    fn qp_step(&mut self, x0: &[T]) -> Result<(NmpcStatus, u32), NmpcError> {
        let dat = self.data;
        let d = dat.dims;
        let (nx, nu, nv, nz, mi) = (d.nx, d.nu, d.nv(), d.nz(), d.m_in());
        let p = split(d, self.work);
        let mut dx = [T::zero(); 16];
        let big = nx > dx.len();
        let (f, rest) = p.step.split_at_mut(nz);
        let (lb, rest) = rest.split_at_mut(nz);
        let (ub, rest) = rest.split_at_mut(nz);
        let (dz, v) = rest.split_at_mut(nz);
        // Δx_0 = x(t) − x̄_0 (kept in the trial part when n > 16).
        let dxs: &mut [T] = if big {
            &mut p.trial[..nx]
        } else {
            &mut dx[..nx]
        };
        for i in 0..nx {
            dxs[i] = x0[i] - p.x[i];
        }
        for i in 0..nz {
            let mut s = p.f0[i];
            for j in 0..nx {
                s += p.fx[i * nx + j] * dxs[j];
            }
            f[i] = s;
            // The slacks ε ≥ 0 are absolute, not steps.
            (lb[i], ub[i]) = if i < nv {
                (
                    lower(dat.u_min[i % nu], p.u[i]),
                    upper(dat.u_max[i % nu], p.u[i]),
                )
            } else {
                (T::zero(), T::lit(crate::qp::NO_BOUND))
            };
        }
        for r in 0..mi {
            let mut s = p.v0[r];
            for j in 0..nx {
                s -= p.vx[r * nx + j] * dxs[j];
            }
            v[r] = s;
        }
        let qp = DenseQp::new(d.qp(), p.linv, &[], p.w).map_err(NmpcError::Qp)?;
        let mut solver =
            DenseSolver::new(qp, p.qp, self.iwork, dat.settings.qp).map_err(NmpcError::Qp)?;
        let info = solver
            .solve(&QpStep::new(f).ineq(v).bounds(lb, ub), dz)
            .map_err(NmpcError::Qp)?;
        // The ℓ1 merit's penalty exceeds every multiplier.
        let lam = solver
            .multipliers()
            .iter()
            .fold(T::zero(), |m, l| m.max(l.abs()));
        self.mem.rho = self.mem.rho.max(T::lit(2.0) * lam + T::one());
        if info.status.is_solved() {
            Ok((NmpcStatus::Iterated, info.iterations))
        } else {
            Ok((NmpcStatus::QpFailed(info.status), info.iterations))
        }
    }

    /// One real-time iteration: [`Nmpc::prepare`] then [`Nmpc::feedback`].
    pub fn step(&mut self, x0: &[T], u: &mut [T]) -> Result<NmpcInfo<T>, NmpcError> {
        self.prepare()?;
        self.feedback(x0, u)
    }

    /// The NLP cost J(Ū) of the current guess from x(t) = `x0` (one simulation).
    pub fn cost(&mut self, x0: &[T]) -> T {
        let d = self.data.dims;
        let p = split(d, self.work);
        let (ut, xt) = p.trial.split_at_mut(d.nv());
        ut.copy_from_slice(p.u);
        merit(self.model, &self.data, x0, ut, xt, p.rk, T::zero()).0
    }

    /// Converge-to-tolerance mode: SQP iterations from the current guess (shifted when one
    /// exists and `shift`, else a cold start) at x(t) until ‖ΔU‖∞ ≤ tolerance·(1 + ‖U‖∞),
    /// each step length chosen by backtracking on ½J + ρ·Σ(state-bound violations).
    pub fn solve(&mut self, x0: &[T], u: &mut [T], shift: bool) -> Result<NmpcInfo<T>, NmpcError> {
        self.check()?;
        let d = self.data.dims;
        if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
            return Err(NmpcError::NonFiniteState(i));
        }
        crate::qp::check_len("u", u.len(), d.nu).map_err(NmpcError::Qp)?;
        if !self.mem.have_guess {
            self.cold_start();
        } else if shift {
            split(d, self.work).u.copy_within(d.nu..d.nv(), 0);
        }
        let mut status = NmpcStatus::IterationLimit;
        let (mut it, mut qp_it) = (0, 0);
        self.mem.damping = T::one();
        self.mem.last_step = T::zero();
        while it < self.data.settings.sqp_iterations {
            it += 1;
            split(d, self.work).x[..d.nx].copy_from_slice(x0);
            self.linearize()?;
            let (st, qi) = self.qp_step(x0)?;
            qp_it = qi;
            if st != NmpcStatus::Iterated {
                status = st;
                break;
            }
            match self.line_search(x0) {
                Some(true) => {
                    status = self.final_status(x0);
                    break;
                }
                Some(false) => {}
                None => {
                    status = NmpcStatus::LineSearchFailed;
                    break;
                }
            }
        }
        let p = split(d, self.work);
        u.copy_from_slice(&p.u[..d.nu]);
        p.u_last.copy_from_slice(u);
        self.mem.have_guess = true;
        self.mem.have_prev = true;
        self.mem.prepared = false;
        let (ut, xt) = p.trial.split_at_mut(d.nv());
        ut.copy_from_slice(p.u);
        let (cost, worst) = nlp_cost(self.model, &self.data, x0, ut, xt, p.rk);
        Ok(NmpcInfo {
            status,
            sqp_iterations: it,
            qp_iterations: qp_it,
            cost: Some(cost),
            max_slack: if d.soft {
                worst.max(T::zero())
            } else {
                T::zero()
            },
        })
    }

    /// Backtracking along ΔU. `Some(true)`: converged (the step was below the tolerance and
    /// taken), `Some(false)`: a step was taken, `None`: no step length decreased the merit.
    fn line_search(&mut self, x0: &[T]) -> Option<bool> {
        let dat = self.data;
        let d = dat.dims;
        let (nv, nz) = (d.nv(), d.nz());
        let rho = self.mem.rho;
        let p = split(d, self.work);
        let dz = &p.step[3 * nz..3 * nz + nv];
        let mut norm_dz = T::zero();
        let mut norm_u = T::zero();
        for i in 0..nv {
            norm_dz = norm_dz.max(dz[i].abs());
            norm_u = norm_u.max(p.u[i].abs());
        }
        // Decrease predicted by the QP model: ΔUᵀHΔU (H's block of U).
        let mut dhd = T::zero();
        for i in 0..nv {
            let mut s = T::zero();
            for j in 0..nv {
                s += p.h[i * nz + j] * dz[j];
            }
            dhd += dz[i] * s;
        }
        let (ut, xt) = p.trial.split_at_mut(nv);
        ut.copy_from_slice(p.u);
        let (c0, v0) = merit(self.model, &dat, x0, ut, xt, p.rk, rho);
        let m0 = T::lit(0.5) * c0 + rho * v0;
        let converged = norm_dz <= dat.settings.tolerance * (T::one() + norm_u);
        // A predicted decrease below the merit's rounding cannot be measured: the full step is
        // taken (the local, Newton-type regime).
        let floor = T::lit(100.0) * T::epsilon() * (T::one() + m0.abs());
        let unmeasurable = T::lit(0.5) * dhd <= floor;
        if unmeasurable && !converged {
            // There the merit cannot judge a step; Gauss–Newton is a fixed-point iteration whose
            // full step may overshoot (large residuals): damp it while it does not contract.
            if self.mem.last_step > T::zero() && norm_dz > T::lit(0.9) * self.mem.last_step {
                self.mem.damping = (self.mem.damping * T::lit(0.5)).max(T::lit(1.0 / 64.0));
            }
            self.mem.last_step = norm_dz;
            let a = self.mem.damping;
            for i in 0..nv {
                p.u[i] = clamp(p.u[i] + a * dz[i], dat.u_min[i % d.nu], dat.u_max[i % d.nu]);
            }
            return Some(false);
        }
        let mut alpha = T::one();
        for _ in 0..=dat.settings.line_search_steps {
            for i in 0..nv {
                ut[i] = clamp(
                    p.u[i] + alpha * dz[i],
                    dat.u_min[i % d.nu],
                    dat.u_max[i % d.nu],
                );
            }
            let (c, v) = merit(self.model, &dat, x0, ut, xt, p.rk, rho);
            let m = T::lit(0.5) * c + rho * v;
            let rel = T::lit(1e-12) * (T::one() + m0.abs());
            let accept =
                m <= m0 - T::lit(1e-4) * alpha * dhd || converged && m <= m0 + rel.max(floor);
            if m.is_finite() && accept {
                p.u.copy_from_slice(ut);
                return Some(converged);
            }
            alpha *= T::lit(0.5);
        }
        if converged {
            return Some(true);
        }
        None
    }

    /// Converged: every state bound met to `tol_feas` (soft bounds: always), else `Infeasible`.
    fn final_status(&mut self, x0: &[T]) -> NmpcStatus {
        let dat = self.data;
        let d = dat.dims;
        if d.soft {
            return NmpcStatus::Converged;
        }
        let p = split(d, self.work);
        let (ut, xt) = p.trial.split_at_mut(d.nv());
        ut.copy_from_slice(p.u);
        let (_, viol) = merit(self.model, &dat, x0, ut, xt, p.rk, T::one());
        if viol <= dat.settings.tol_feas {
            NmpcStatus::Converged
        } else {
            NmpcStatus::Infeasible
        }
    }
}

fn lower<T: Real>(bound: T, u: T) -> T {
    if crate::qp::no_lower(bound) {
        bound
    } else {
        bound - u
    }
}

fn upper<T: Real>(bound: T, u: T) -> T {
    if crate::qp::no_upper(bound) {
        bound
    } else {
        bound - u
    }
}

/// Simulates `u` from `x0` into `x` ((N+1)·n) and returns (J, Σ state-bound violations);
/// (∞, ∞) when the simulation is not finite. With soft state bounds J includes the penalty
/// Σ_b (ρ ε_b + w ε_b²) of the smallest slacks ε_b = max(0, max_k violation of row b), and
/// the violation sum is 0.
fn merit<T: Real, M: NmpcModel<T> + ?Sized>(
    model: &M,
    d: &NmpcData<'_, T>,
    x0: &[T],
    u: &[T],
    x: &mut [T],
    rk: &mut [T],
    _rho: T,
) -> (T, T) {
    let (nx, nu, n) = (d.dims.nx, d.dims.nu, d.dims.horizon);
    x[..nx].copy_from_slice(x0);
    let mut cost = T::zero();
    let mut viol = T::zero();
    for k in 0..n {
        let (xk, xn) = x[k * nx..(k + 2) * nx].split_at_mut(nx);
        let uk = &u[k * nu..(k + 1) * nu];
        if !phi(model, xk, uk, d.ts, d.substeps, xn, None, rk) {
            return (T::infinity(), T::infinity());
        }
        for i in 0..nx {
            let e = xk[i] - d.x_ref[i];
            cost += d.q[i] * e * e;
        }
        for j in 0..nu {
            let e = uk[j] - d.u_ref[j];
            cost += d.r[j] * e * e;
        }
        if !d.dims.soft {
            for (b, &i) in d.xb_index.iter().enumerate() {
                viol += (d.xb_sign[b] * xn[i] - d.xb_bound[b]).max(T::zero());
            }
        }
    }
    let xn = &x[n * nx..(n + 1) * nx];
    for i in 0..nx {
        for j in 0..nx {
            cost += (xn[i] - d.x_ref[i]) * d.p[i * nx + j] * (xn[j] - d.x_ref[j]);
        }
    }
    if d.dims.soft {
        for b in 0..d.dims.nb {
            let eps = row_violation(d, x, b).max(T::zero());
            cost += d.soft[0] * eps + d.soft[1] * eps * eps;
        }
    }
    (cost, viol)
}

/// max_{k = 1..N} (s·x_k[i] − s·bound) of state-bound row `b` along the trajectory `x`.
fn row_violation<T: Real>(d: &NmpcData<'_, T>, x: &[T], b: usize) -> T {
    let (nx, i) = (d.dims.nx, d.xb_index[b]);
    let mut worst = -T::infinity();
    for k in 1..=d.dims.horizon {
        worst = worst.max(d.xb_sign[b] * x[k * nx + i] - d.xb_bound[b]);
    }
    worst
}

/// The rate rows of one stage, in order: (input j, sign s, s·bound) of the row
/// s·(u_k − u_{k−1})_j ≤ s·bound, upper before lower, absent limits skipped.
fn rate_rows<'a, T: Real>(d: &'a NmpcData<'_, T>) -> impl Iterator<Item = (usize, T, T)> + 'a {
    (0..d.dims.nu).flat_map(move |j| {
        let up = (!crate::qp::no_upper(d.du_max[j])).then(|| (j, T::one(), d.du_max[j]));
        let lo = (!crate::qp::no_lower(d.du_min[j])).then(|| (j, -T::one(), -d.du_min[j]));
        up.into_iter().chain(lo)
    })
}

/// Rows of the rate bounds (after the N·nb state-bound rows): W = s·(e_{k,j} − e_{k−1,j}),
/// v_0 = s·b − s·(Ū_{k,j} − Ū_{k−1,j}) with Ū_{−1} = u_{−1} (`prev`; stage 0's rows are
/// absent without it), v_x = 0. W must be zero on entry.
fn rate_rows_fill<T: Real>(
    dat: &NmpcData<'_, T>,
    u: &[T],
    prev: Option<&[T]>,
    w: &mut [T],
    v0: &mut [T],
    vx: &mut [T],
) {
    let d = dat.dims;
    let (nx, nu, nz) = (d.nx, d.nu, d.nz());
    let first = d.horizon * d.nb;
    for k in 0..d.horizon {
        for (c, (j, s, b)) in rate_rows(dat).enumerate() {
            let r = first + k * d.nr + c;
            let i = k * nu + j;
            w[r * nz + i] = s;
            let before = if k > 0 {
                w[r * nz + i - nu] = -s;
                Some(u[i - nu])
            } else {
                prev.map(|p| p[j])
            };
            v0[r] = match before {
                Some(ub) => b - s * (u[i] - ub),
                None => T::lit(crate::qp::NO_BOUND),
            };
            vx[r * nx..(r + 1) * nx].fill(T::zero());
        }
    }
}

/// The NLP cost J(U) from `x0` (with soft bounds: plus the slack penalty) and the largest
/// state-bound violation of its trajectory (with soft bounds: the largest slack), for
/// tests and examples (`x` (N+1)·n and `rk` [`phi_work_len`] are scratch).
pub fn nlp_cost<T: Real, M: NmpcModel<T> + ?Sized>(
    model: &M,
    d: &NmpcData<'_, T>,
    x0: &[T],
    u: &[T],
    x: &mut [T],
    rk: &mut [T],
) -> (T, T) {
    let (c, _) = merit(model, d, x0, u, x, rk, T::zero());
    let mut worst = T::zero();
    for b in 0..d.dims.nb {
        worst = worst.max(row_violation(d, x, b));
    }
    (c, worst)
}

/// E_k = A_{k−1}⋯A_0 and G_k = ∂x_k/∂U (block j: A_{k−1}⋯A_{j+1}B_j for j < k).
fn condense<T: Real>(dat: &NmpcData<'_, T>, a: &[T], b: &[T], g: &mut [T], e: &mut [T]) {
    let d = dat.dims;
    let (nx, nu, n, nv) = (d.nx, d.nu, d.horizon, d.nv());
    let (nn, gn) = (nx * nx, nx * nv);
    g.fill(T::zero());
    for k in 0..n {
        let ak = &a[k * nn..(k + 1) * nn];
        // E_{k+1} = A_k E_k (E_0 = I).
        for i in 0..nx {
            for j in 0..nx {
                let mut s = T::zero();
                if k == 0 {
                    s = ak[i * nx + j];
                } else {
                    for l in 0..nx {
                        s += ak[i * nx + l] * e[(k - 1) * nn + l * nx + j];
                    }
                }
                e[k * nn + i * nx + j] = s;
            }
        }
        // G_{k+1} = A_k G_k on the columns of u_0..u_{k−1}, then B_k.
        let cols = k * nu;
        for i in 0..nx {
            for c in 0..cols {
                let mut s = T::zero();
                for l in 0..nx {
                    s += ak[i * nx + l] * g[(k - 1) * gn + l * nv + c];
                }
                g[k * gn + i * nv + c] = s;
            }
            for j in 0..nu {
                g[k * gn + i * nv + cols + j] = b[k * nx * nu + i * nu + j];
            }
        }
    }
}

/// H = Σ_k G_kᵀQ_kG_k + diag(R), F_0 = Σ_k G_kᵀQ_k(x̄_k − x_r) + R(Ū − u_r),
/// F_x = Σ_k G_kᵀQ_kE_k (Q_N = P), exploiting that G_k has only its first k·m columns.
#[allow(clippy::too_many_arguments)]
fn hessian<T: Real>(
    dat: &NmpcData<'_, T>,
    g: &[T],
    e: &[T],
    x: &[T],
    u: &[T],
    h: &mut [T],
    f0: &mut [T],
    fx: &mut [T],
) {
    let d = dat.dims;
    let (nx, nu, n, nv, nz) = (d.nx, d.nu, d.horizon, d.nv(), d.nz());
    let gn = nx * nv;
    h.fill(T::zero());
    fx.fill(T::zero());
    for i in 0..nv {
        h[i * nz + i] = dat.r[i % nu];
        f0[i] = dat.r[i % nu] * (u[i] - dat.u_ref[i % nu]);
    }
    // The slacks: ½ of ρ ε + w ε² (the QP is that of ½J).
    for i in nv..nz {
        h[i * nz + i] = dat.soft[1];
        f0[i] = T::lit(0.5) * dat.soft[0];
    }
    let q_of = |k: usize, i: usize, j: usize| {
        if k == n {
            dat.p[i * nx + j]
        } else if i == j {
            dat.q[i]
        } else {
            T::zero()
        }
    };
    for k in 1..=n {
        let gk = &g[(k - 1) * gn..k * gn];
        let ek = &e[(k - 1) * nx * nx..k * nx * nx];
        let cols = k * nu;
        // QG_k (nx × cols) row by row, then accumulate.
        for i in 0..nx {
            for l in 0..nx {
                let qil = q_of(k, i, l);
                if qil == T::zero() {
                    continue;
                }
                let gi = &gk[i * nv..i * nv + cols];
                let gl = &gk[l * nv..l * nv + cols];
                let el = &ek[l * nx..(l + 1) * nx];
                let dl = x[k * nx + l] - dat.x_ref[l];
                for a in 0..cols {
                    let w = gi[a] * qil;
                    if w == T::zero() {
                        continue;
                    }
                    let row = &mut h[a * nz..a * nz + cols];
                    for (hb, gb) in row.iter_mut().zip(gl) {
                        *hb += w * *gb;
                    }
                    f0[a] += w * dl;
                    for (fj, ej) in fx[a * nx..(a + 1) * nx].iter_mut().zip(el) {
                        *fj += w * *ej;
                    }
                }
            }
        }
    }
}

/// Makes H exactly symmetric (its two triangles are summed in different orders).
fn symmetrize<T: Real>(h: &mut [T], nv: usize) {
    let half = T::lit(0.5);
    for i in 0..nv {
        for j in 0..i {
            let v = (h[i * nv + j] + h[j * nv + i]) * half;
            h[i * nv + j] = v;
            h[j * nv + i] = v;
        }
    }
}

/// Rows of the state bounds: W = s·G_k[i] (soft: −1 on the row's slack), v_0 = s·b − s·x̄_k[i],
/// v_x = s·E_k[i]. W must be zero on entry.
#[allow(clippy::too_many_arguments)]
fn state_rows<T: Real>(
    dat: &NmpcData<'_, T>,
    g: &[T],
    e: &[T],
    x: &[T],
    w: &mut [T],
    v0: &mut [T],
    vx: &mut [T],
) {
    let d = dat.dims;
    let (nx, n, nv, nz, nb) = (d.nx, d.horizon, d.nv(), d.nz(), d.nb);
    for k in 1..=n {
        for (b, &i) in dat.xb_index.iter().enumerate() {
            let r = (k - 1) * nb + b;
            let s = dat.xb_sign[b];
            let grow = &g[(k - 1) * nx * nv + i * nv..(k - 1) * nx * nv + (i + 1) * nv];
            for (wv, gv) in w[r * nz..r * nz + nv].iter_mut().zip(grow) {
                *wv = s * *gv;
            }
            if d.soft {
                w[r * nz + nv + b] = -T::one();
            }
            v0[r] = dat.xb_bound[b] - s * x[k * nx + i];
            for j in 0..nx {
                vx[r * nx + j] = s * e[(k - 1) * nx * nx + i * nx + j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ1 = x2, ẋ2 = −sin x1 + u (the pendulum with unit constants).
    struct Pend;
    impl NmpcModel<f64> for Pend {
        fn rhs(&self, x: &[f64], u: &[f64], f: &mut [f64]) {
            f[0] = x[1];
            f[1] = -x[0].sin() + u[0];
        }
        fn rhs_jac(&self, x: &[f64], u: &[f64], f: &mut [f64], jx: &mut [f64], ju: &mut [f64]) {
            self.rhs(x, u, f);
            jx.copy_from_slice(&[0.0, 1.0, -x[0].cos(), 0.0]);
            ju.copy_from_slice(&[0.0, 1.0]);
        }
    }

    #[test]
    fn phi_sensitivities_match_central_differences() {
        let mut rk = [0.0; phi_work_len(2, 1)];
        let (x, u) = ([0.7, -0.3], [0.4]);
        let (mut xn, mut a, mut b) = ([0.0; 2], [0.0; 4], [0.0; 2]);
        assert!(phi(
            &Pend,
            &x,
            &u,
            0.1,
            3,
            &mut xn,
            Some((&mut a, &mut b)),
            &mut rk
        ));
        let h = 1e-6;
        for j in 0..3 {
            let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
            if j < 2 {
                xp[j] += h;
                xm[j] -= h;
            } else {
                up[0] += h;
                um[0] -= h;
            }
            let (mut p, mut m) = ([0.0; 2], [0.0; 2]);
            phi(&Pend, &xp, &up, 0.1, 3, &mut p, None, &mut rk);
            phi(&Pend, &xm, &um, 0.1, 3, &mut m, None, &mut rk);
            for i in 0..2 {
                let fd = (p[i] - m[i]) / (2.0 * h);
                let ex = if j < 2 { a[i * 2 + j] } else { b[i] };
                assert!((fd - ex).abs() < 1e-8, "({i},{j}): {fd} vs {ex}");
            }
        }
    }
}

#[cfg(test)]
mod solve_tests {
    use super::*;

    /// The pendulum (2.150) with m = l = 1, g = 9.81.
    struct P9;
    impl NmpcModel<f64> for P9 {
        fn rhs(&self, x: &[f64], u: &[f64], f: &mut [f64]) {
            f[0] = x[1];
            f[1] = -9.81 * x[0].sin() + u[0];
        }
        fn rhs_jac(&self, x: &[f64], u: &[f64], f: &mut [f64], jx: &mut [f64], ju: &mut [f64]) {
            self.rhs(x, u, f);
            jx.copy_from_slice(&[0.0, 1.0, -9.81 * x[0].cos(), 0.0]);
            ju.copy_from_slice(&[0.0, 1.0]);
        }
    }

    /// The converge mode reaches its tolerance below the merit's rounding floor (the full step
    /// is taken there), in a few Gauss–Newton iterations, and a second solve from the answer
    /// stops at once.
    #[test]
    fn solve_converges_past_the_rounding_floor_of_the_merit() {
        const D: NmpcDims = NmpcDims {
            nx: 2,
            nu: 1,
            horizon: 20,
            nb: 0,
            nr: 0,
            soft: false,
        };
        let mut work = [0.0; work_len(D)];
        let mut iwork = [0; iwork_len(D)];
        let mut mem = NmpcMem::default();
        let data = NmpcData {
            dims: D,
            ts: 0.05,
            substeps: 2,
            q: &[10.0, 1.0],
            r: &[0.1],
            p: &[10.0, 0.0, 0.0, 1.0],
            x_ref: &[core::f64::consts::PI, 0.0],
            u_ref: &[0.0],
            u_min: &[-5.0],
            u_max: &[5.0],
            xb_index: &[],
            xb_sign: &[],
            xb_bound: &[],
            du_min: &[-1e30],
            du_max: &[1e30],
            soft: [0.0, 0.0],
            settings: NmpcSettings {
                tolerance: 1e-11,
                ..NmpcSettings::default()
            },
        };
        let mut c = Nmpc {
            model: &P9,
            data,
            work: &mut work,
            iwork: &mut iwork,
            mem: &mut mem,
        };
        c.cold_start();
        let x0 = [core::f64::consts::PI + 0.5, -1.0];
        let mut u = [0.0];
        let info = c.solve(&x0, &mut u, false).unwrap();
        assert_eq!(info.status, NmpcStatus::Converged);
        assert!(info.sqp_iterations < 15, "{info:?}");
        let again = c.solve(&x0, &mut u, false).unwrap();
        assert_eq!(again.status, NmpcStatus::Converged);
        assert!(again.sqp_iterations <= 2, "{again:?}");
    }
}
