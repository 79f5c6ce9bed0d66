//! The mutable state of a generated linear-MPC controller as one owned value: the arrays and
//! flags [`MpcState`] borrows, with sizes as const generics, so the emitted controller holds
//! one field (`__mpc_ws`) instead of one per array, builds it in place through
//! [`Workspace::init_in_place`] and hands it to the runtime through [`Workspace::state`].
//!
//! Rust has no arithmetic on const generics on stable: every length is its own parameter,
//! which the emitted code passes as a literal or a const-fn call on its own constants
//! (`{ qp::dense::work_len(Plant::QP_DIMS) }`). An absent part has length 0.

use super::MpcState;
use super::place::fill;
use crate::Real;

/// The arrays and flags of a controller's step (see [`MpcState`] for each one's meaning).
///
/// The lengths: `NX` states (x_ref, x_prev), `NU` inputs (u_ref, u_prev), `NY` tracked outputs
/// (y_ref), `ND` disturbance estimates (d̂: NU with offset-free tracking, else 0), `NP` the
/// parameter vector p, `NZ` the decision vector (F, z_unc, z), `NUS` the input sequence
/// (N·NU), `M_IN` inequality rows (v, W z_unc), `M_EQ` equality rows (q), `W` and `IW` the
/// dense solver's workspaces ([`crate::qp::dense::work_len`], [`crate::qp::dense::iwork_len`])
/// and `S` the ball screen's ([`crate::qp::screen::work_len`], 0: no screen).
#[derive(Debug, Clone)]
pub struct Workspace<
    T,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const ND: usize,
    const NP: usize,
    const NZ: usize,
    const NUS: usize,
    const M_IN: usize,
    const M_EQ: usize,
    const W: usize,
    const IW: usize,
    const S: usize,
> {
    /// Dense solver workspace.
    pub work: [T; W],
    /// Dense solver integer workspace: the active set kept for the warm start.
    pub iwork: [usize; IW],
    /// Parameter vector p.
    pub p: [T; NP],
    /// Linear term F.
    pub f: [T; NZ],
    /// Inequality right-hand side v.
    pub v: [T; M_IN],
    /// Equality right-hand side q.
    pub q: [T; M_EQ],
    /// Unconstrained optimum.
    pub z_unc: [T; NZ],
    /// Solution.
    pub z: [T; NZ],
    /// W z_unc.
    pub wz: [T; M_IN],
    /// Input sequence U of the last step.
    pub u_seq: [T; NUS],
    /// State reference x_r.
    pub x_ref: [T; NX],
    /// Input reference u_r.
    pub u_ref: [T; NU],
    /// Output reference y_r.
    pub y_ref: [T; NY],
    /// Disturbance estimate d̂.
    pub d_hat: [T; ND],
    /// Previous measured state.
    pub x_prev: [T; NX],
    /// Previous applied input.
    pub u_prev: [T; NU],
    /// Whether `x_prev`/`u_prev` hold a previous step.
    pub have_prev: bool,
    /// Whether the references are targets computed from `y_ref` (and d̂) at each step.
    pub output_tracking: bool,
    /// Workspace of the ball screen, initialised by [`super::init_screen`].
    pub screen: [T; S],
}

impl<
    T: Real,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const ND: usize,
    const NP: usize,
    const NZ: usize,
    const NUS: usize,
    const M_IN: usize,
    const M_EQ: usize,
    const W: usize,
    const IW: usize,
    const S: usize,
> Workspace<T, NX, NU, NY, ND, NP, NZ, NUS, M_IN, M_EQ, W, IW, S>
{
    /// Writes the cold-start workspace at `dst` — every array zero (the references too: set
    /// the declared ones afterwards), no history, no output tracking — field by field and
    /// arrays element by element, so no copy of it is built anywhere else (the dense solver's
    /// workspace alone is megabytes at long horizons).
    ///
    /// # Safety
    ///
    /// `dst` must be valid for writes and aligned (e.g. the `addr_of_mut!` pointer of the
    /// field of a `MaybeUninit` controller). No reference to `*dst` is formed, so it may be
    /// uninitialised; after the call it is initialised.
    #[inline]
    pub unsafe fn init_in_place(dst: *mut Self) {
        let z = T::zero();
        // SAFETY: every field pointer is derived from the caller's valid, aligned `dst`
        // with `addr_of_mut!` (no reference to uninitialised memory); each field is
        // written once, so all of `*dst` is initialised at the end.
        unsafe {
            fill(&raw mut (*dst).work, z);
            fill(&raw mut (*dst).iwork, 0usize);
            fill(&raw mut (*dst).p, z);
            fill(&raw mut (*dst).f, z);
            fill(&raw mut (*dst).v, z);
            fill(&raw mut (*dst).q, z);
            fill(&raw mut (*dst).z_unc, z);
            fill(&raw mut (*dst).z, z);
            fill(&raw mut (*dst).wz, z);
            fill(&raw mut (*dst).u_seq, z);
            fill(&raw mut (*dst).x_ref, z);
            fill(&raw mut (*dst).u_ref, z);
            fill(&raw mut (*dst).y_ref, z);
            fill(&raw mut (*dst).d_hat, z);
            fill(&raw mut (*dst).x_prev, z);
            fill(&raw mut (*dst).u_prev, z);
            (&raw mut (*dst).have_prev).write(false);
            (&raw mut (*dst).output_tracking).write(false);
            fill(&raw mut (*dst).screen, z);
        }
    }

    /// The cold-start workspace ([`Self::init_in_place`]) by value: for controllers built on
    /// the stack anyway.
    pub fn zeroed() -> Self {
        let mut slot = core::mem::MaybeUninit::<Self>::uninit();
        // SAFETY: the slot's pointer is valid and aligned; `init_in_place` initialises it.
        unsafe {
            Self::init_in_place(slot.as_mut_ptr());
            slot.assume_init()
        }
    }

    /// The runtime's view of the workspace, borrowed for a step or a reference change.
    #[inline]
    pub fn state(&mut self) -> MpcState<'_, T> {
        MpcState {
            work: &mut self.work,
            iwork: &mut self.iwork,
            p: &mut self.p,
            f: &mut self.f,
            v: &mut self.v,
            q: &mut self.q,
            z_unc: &mut self.z_unc,
            z: &mut self.z,
            wz: &mut self.wz,
            u_seq: &mut self.u_seq,
            x_ref: &mut self.x_ref,
            u_ref: &mut self.u_ref,
            y_ref: &mut self.y_ref,
            d_hat: &mut self.d_hat,
            x_prev: &mut self.x_prev,
            u_prev: &mut self.u_prev,
            have_prev: &mut self.have_prev,
            output_tracking: &mut self.output_tracking,
            screen: &mut self.screen,
        }
    }

    /// Forgets the history: the warm-start active set, the previous input and state, and the
    /// disturbance estimate (the references and the screen stay).
    pub fn reset(&mut self) {
        // The active set only: the solver's tables (prepared at construction) are not history.
        crate::qp::dense::DenseSolver::<T>::clear_active_set(&mut self.iwork);
        self.have_prev = false;
        self.d_hat.fill(T::zero());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Ws = Workspace<f64, 2, 1, 1, 1, 4, 3, 3, 2, 1, 5, 6, 7>;

    #[test]
    fn cold_start_and_reset() {
        let mut ws = Ws::zeroed();
        assert!(ws.work.iter().chain(&ws.screen).all(|v| *v == 0.0));
        assert!(ws.iwork.iter().all(|v| *v == 0) && !ws.have_prev && !ws.output_tracking);
        let st = ws.state();
        assert_eq!(
            (st.work.len(), st.iwork.len(), st.p.len(), st.u_seq.len()),
            (5, 6, 4, 3)
        );
        assert_eq!((st.x_ref.len(), st.y_ref.len(), st.screen.len()), (2, 1, 7));
        *st.have_prev = true;
        st.iwork[0] = 3;
        st.d_hat[0] = 1.5;
        st.x_ref[1] = 2.0;
        ws.reset();
        assert!(!ws.have_prev && ws.iwork[0] == 0 && ws.d_hat[0] == 0.0);
        assert_eq!(ws.x_ref, [0.0, 2.0]);
    }
}
