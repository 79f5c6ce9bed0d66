//! The screened step (the unconstrained optimum certified by `qp::screen`, F, v and W z
//! skipped) gives what the full step gives: the same runtime step driven on the emitted tables
//! twice along one closed loop, once with an initialised screen workspace and once without
//! (every step solved in full), for models with state bounds, rate bounds, prestabilisation
//! with a reference, and offset-free output tracking under a load.
//!
//! A state prepared at construction (`controller::prepare`) steps bit-identically to one that
//! is not (same loops).
//!
//! The fixed-size unconstrained path of the emitted step (`controller::fixed`) is checked the
//! same way: the emitted `step` (fixed path, else the general one) and the fixed path alone
//! against the full step along closed loops, with rows and with a reference changed midway.
#![allow(clippy::needless_range_loop)]

use mpc::__private::controller::fixed::{self, Fixed, FixedBounds, FixedState};
use mpc::__private::controller::{self, MpcData, MpcState, Tables};
use mpc::__private::qp::screen;
use mpc::controller::MpcStatus;
use mpc::qp::{QpSettings, dense};

/// Double integrator with a hard velocity bound.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-1e30, -0.5], x_max = [1e30, 0.5],
)]
pub struct HardDi;

/// Input-rate bounds |u(k) − u(k−1)| ≤ 0.1 and a velocity bound.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], du_min = [-0.1], du_max = [0.1],
    x_min = [-1e30, -1.5], x_max = [1e30, 1.5],
)]
pub struct RateDi;

/// AFTI-16, prestabilised, tracking a state reference.
#[mpc::linear_mpc(
    a_c = [[-0.0151, -60.5651, 0.0, -32.174], [-0.0001, -1.3411, 0.9929, 0.0], [0.00018, 43.2541, -0.86939, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b_c = [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0.0, 0.0]],
    sample_time = 0.05,
    q = diag(1e-6, 10.000001, 1e-6, 10.000001), r = diag(0.01, 0.01), p = diag(1e-6, 10.000001, 1e-6, 10.000001),
    horizon = 10, u_min = [-25.0, -25.0], u_max = [25.0, 25.0],
    x_min = [-1e30, -0.5, -1e30, -1e30], x_max = [1e30, 0.5, 1e30, 1e30], x_ref = [0.0, 0.0, 0.0, 10.0],
    prestabilize = true,
)]
pub struct AftiPre;

/// Offset-free tracking of y = x1 with a velocity bound.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.05, 0.95]], b = [[0.0], [0.1]], c = [[1.0, 0.0]],
    q = diag(1.0, 0.1), r = [[0.01]], horizon = 20,
    u_min = [-5.0], u_max = [5.0], x_min = [-1e30, -0.6], x_max = [1e30, 0.6],
    y_ref = [1.0], offset_free = true,
)]
pub struct OffsetFree;

/// [`HardDi`] tracking a position reference.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-1e30, -0.5], x_max = [1e30, 0.5],
    x_ref = [0.0, 0.0],
)]
pub struct HardDiRef;

/// AFTI-16 (unstable, not prestabilised) tracking a pitch reference, with its angle-of-attack
/// bound over the horizon: 20 rows in 10 opposite pairs.
#[mpc::linear_mpc(
    a_c = [[-0.0151, -60.5651, 0.0, -32.174], [-0.0001, -1.3411, 0.9929, 0.0], [0.00018, 43.2541, -0.86939, 0.0], [0.0, 0.0, 1.0, 0.0]],
    b_c = [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0.0, 0.0]],
    sample_time = 0.05,
    q = diag(1e-6, 10.000001, 1e-6, 10.000001), r = diag(0.01, 0.01), p = diag(1e-6, 10.000001, 1e-6, 10.000001),
    horizon = 10, u_min = [-25.0, -25.0], u_max = [25.0, 25.0],
    x_min = [-1e30, -0.5, -1e30, -1e30], x_max = [1e30, 0.5, 1e30, 1e30], x_ref = [0.0, 0.0, 0.0, 10.0],
)]
pub struct AftiTrack;

/// max_i |a_i − b_i|.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
}

/// The arrays of one controller state.
struct Ws {
    work: Vec<f64>,
    iwork: Vec<usize>,
    p: Vec<f64>,
    f: Vec<f64>,
    v: Vec<f64>,
    q: Vec<f64>,
    z_unc: Vec<f64>,
    z: Vec<f64>,
    wz: Vec<f64>,
    u_seq: Vec<f64>,
    x_ref: Vec<f64>,
    u_ref: Vec<f64>,
    y_ref: Vec<f64>,
    d_hat: Vec<f64>,
    x_prev: Vec<f64>,
    u_prev: Vec<f64>,
    have_prev: bool,
    output_tracking: bool,
    screen: Vec<f64>,
}

impl Ws {
    fn new(d: &MpcData<'_, f64>, screened: bool, x_ref: &[f64]) -> Self {
        let (n, m, nz) = (d.nx, d.nu, d.dims.n);
        let mut screen = if screened {
            vec![0.0; screen::work_len(d.dims.m_in, d.np)]
        } else {
            vec![]
        };
        if screened {
            controller::init_screen(d, &mut screen);
        }
        Ws {
            work: vec![0.0; dense::work_len(d.dims)],
            iwork: vec![0; dense::iwork_len(d.dims)],
            p: vec![0.0; d.np],
            f: vec![0.0; nz],
            v: vec![0.0; d.dims.m_in],
            q: vec![0.0; d.dims.m_eq],
            z_unc: vec![0.0; nz],
            z: vec![0.0; nz],
            wz: vec![0.0; d.dims.m_in],
            u_seq: vec![0.0; d.horizon * m],
            x_ref: x_ref.to_vec(),
            u_ref: vec![0.0; m],
            y_ref: vec![0.0; d.target.map_or(0, |t| t.ny)],
            d_hat: vec![0.0; if d.disturbance.is_some() { m } else { 0 }],
            x_prev: vec![0.0; n],
            u_prev: vec![0.0; m],
            have_prev: false,
            output_tracking: false,
            screen,
        }
    }

    fn state(&mut self) -> MpcState<'_, f64> {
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
}

/// Runs both states along the closed loop x⁺ = A x + B (u + load) + w (seeded w); returns on
/// how many steps the screened state skipped the full path (its QP's z was not written).
fn compare(
    d: &MpcData<'_, f64>,
    a: &[f64],
    b: &[f64],
    x0: &[f64],
    x_ref: &[f64],
    y_ref: Option<&[f64]>,
    (load, w): (f64, f64),
) -> usize {
    assert!(
        d.dims.m_in > 0,
        "the unscreened reference needs rows to fall through"
    );
    let (n, m) = (d.nx, d.nu);
    let set = QpSettings::<f64>::dense();
    let mut s = Ws::new(d, true, x_ref);
    let mut r = Ws::new(d, false, x_ref);
    // Prepared at construction (`controller::prepare`: the solver's tables, bound columns, the
    // right-hand sides' pairs), else as `r`: its steps must be bit-identical to `r`'s.
    let mut pr = Ws::new(d, false, x_ref);
    controller::prepare(d, &mut pr.state());
    if let Some(y) = y_ref {
        controller::set_output_reference(d, &mut pr.state(), y).unwrap();
        controller::set_output_reference(d, &mut s.state(), y).unwrap();
        controller::set_output_reference(d, &mut r.state(), y).unwrap();
    }
    let mut x = x0.to_vec();
    let mut seed = 0x5C4EE7u64;
    let (mut skipped, mut solved) = (0, 0);
    for k in 0..300 {
        // The shortcut reads U from z_unc and leaves the QP's z as it was: NaN before the step
        // marks it (its last entry: the observer uses z[..m] as scratch; v and F are no sign,
        // the screen's evaluation leaves v and the least-distance path leaves F unevaluated).
        let z_before = s.z.clone();
        s.z.fill(f64::NAN);
        let st_s = controller::step(d, &set, &mut s.state(), &x)
            .unwrap()
            .status;
        if s.z.last().is_some_and(|v| v.is_nan()) {
            skipped += 1;
            s.z = z_before;
        }
        let st_r = controller::step(d, &set, &mut r.state(), &x)
            .unwrap()
            .status;
        assert_eq!(st_s, st_r, "status at step {k}");
        let st_p = controller::step(d, &set, &mut pr.state(), &x)
            .unwrap()
            .status;
        assert_eq!(
            (st_p, &pr.u_seq),
            (st_r, &r.u_seq),
            "prepared state at step {k}"
        );
        let diff = max_diff(&s.u_seq, &r.u_seq);
        assert!(diff <= 1e-9, "step {k}: screened U differs by {diff:e}");
        if st_s == MpcStatus::Solved {
            solved += 1;
        }
        let mut xn = vec![0.0; n];
        for i in 0..n {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let e = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * w;
            xn[i] = e;
            for j in 0..n {
                xn[i] += a[i * n + j] * x[j];
            }
            for j in 0..m {
                xn[i] += b[i * m + j] * (s.u_seq[j] + load);
            }
        }
        x = xn;
    }
    assert!(solved > 250, "only {solved} of 300 steps solved");
    skipped
}

#[test]
fn screened_steps_equal_full_steps_with_state_bounds() {
    let d = <HardDi as Tables<f64>>::DATA;
    let z = compare(
        &d,
        &HardDi::A,
        &HardDi::B,
        &[3.0, 0.0],
        &[0.0; 2],
        None,
        (0.0, 0.05),
    );
    assert!(z > 50, "the shortcut was taken on {z} steps");
}

#[test]
fn screened_steps_equal_full_steps_with_rate_bounds() {
    let d = <RateDi as Tables<f64>>::DATA;
    let z = compare(
        &d,
        &RateDi::A,
        &RateDi::B,
        &[2.0, 0.0],
        &[0.0; 2],
        None,
        (0.0, 0.02),
    );
    assert!(z > 50, "the shortcut was taken on {z} steps");
}

#[test]
fn screened_steps_equal_full_steps_prestabilised_with_a_reference() {
    let d = <AftiPre as Tables<f64>>::DATA;
    let z = compare(
        &d,
        &AftiPre::A,
        &AftiPre::B,
        &[0.0; 4],
        &[0.0, 0.0, 0.0, 10.0],
        None,
        (0.0, 0.01),
    );
    assert!(z > 50, "the shortcut was taken on {z} steps");
}

#[test]
fn screened_steps_equal_full_steps_offset_free_under_a_load() {
    let d = <OffsetFree as Tables<f64>>::DATA;
    let z = compare(
        &d,
        &OffsetFree::A,
        &OffsetFree::B,
        &[0.0; 2],
        &[0.0; 2],
        Some(&[1.0]),
        (-0.7, 0.001),
    );
    assert!(z > 50, "the shortcut was taken on {z} steps");
}

/// Drives an emitted controller along x⁺ = A x + B u + w from `x0` and, on the same states,
/// the full runtime step (no screen) and the fixed path alone (own [`FixedState`]); at step
/// `switch` the state reference becomes `x_ref2`. Every emitted step equals the full one (status
/// and U to 1e-9); wherever the fixed path accepts, the full step is solved with that U.
/// Returns how often the fixed path accepted and how often it used its ball.
macro_rules! fixed_loop {
    ($plant:ty, $ctrl:ty, $mi:expr, $x0:expr, $x_ref2:expr, $switch:expr, $w:expr) => {{
        type P = $plant;
        const NX: usize = P::NX;
        const NZ: usize = P::N_VAR;
        let d = <P as Tables<f64>>::DATA;
        let tab = <P as Fixed<f64, NX, NZ, { $mi }>>::FIXED;
        let bounds = FixedBounds {
            lb: &P::__MPC_LB0,
            ub: &P::__MPC_UB0,
        };
        let mut c = <$ctrl>::new();
        let (x_ref1, u_ref) = (c.reference().0.to_vec(), vec![0.0; P::NU]);
        let mut full = Ws::new(&d, false, &x_ref1);
        let mut fx = FixedState::<f64, NX, NZ, { $mi }>::new(&d, &tab, &x_ref1, &u_ref);
        let set = QpSettings::<f64>::dense();
        let mut x: [f64; NX] = $x0;
        let mut seed = 0xF1DEu64;
        let (mut accepted, mut in_ball) = (0, 0);
        for k in 0..300 {
            if k == $switch {
                let x_ref2: [f64; NX] = $x_ref2;
                c.set_reference(&x_ref2, &[0.0; P::NU]).unwrap();
                controller::set_reference(&mut full.state(), &x_ref2, &u_ref).unwrap();
                fx.set_references(&d, &tab, &x_ref2, &u_ref);
            }
            let s = c.step(&x).unwrap();
            let st = controller::step(&d, &set, &mut full.state(), &x)
                .unwrap()
                .status;
            assert_eq!(s.status, st, "status at step {k}");
            let u_seq = c.u_seq();
            let diff = max_diff(&u_seq, &full.u_seq);
            assert!(
                diff <= 1e-9,
                "step {k}: emitted U differs from the full step by {diff:e}"
            );
            let r0 = fx.radius;
            let mut z = [0.0; NZ];
            if fixed::try_unconstrained(&tab, bounds, &mut fx, &x, &mut z) {
                accepted += 1;
                if r0 > 0.0 && fx.radius == r0 {
                    in_ball += 1;
                }
                assert_eq!(st, MpcStatus::Solved, "step {k}");
                let diff = max_diff(&z, &full.u_seq);
                assert!(
                    diff <= 1e-9,
                    "step {k}: the fixed path's U differs by {diff:e}"
                );
            }
            let mut xn = [0.0; NX];
            for i in 0..NX {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                xn[i] = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * $w;
                for j in 0..NX {
                    xn[i] += P::A[i * NX + j] * x[j];
                }
                for j in 0..P::NU {
                    xn[i] += P::B[i * P::NU + j] * s.u[j];
                }
            }
            x = xn;
        }
        (accepted, in_ball)
    }};
}

#[test]
fn fixed_path_equals_full_steps_with_state_bounds() {
    // 2 × 20 velocity-bound rows in 20 pairs.
    let (accepted, in_ball) = fixed_loop!(
        HardDiRef,
        HardDiRefMpc<f64>,
        20,
        [3.0, 0.0],
        [0.5, 0.0],
        150,
        0.05
    );
    assert!(
        accepted > 100 && in_ball > 20,
        "accepted {accepted}, in the ball {in_ball}"
    );
}

#[test]
fn fixed_path_equals_full_steps_tracking_a_changed_reference() {
    let (accepted, _) = fixed_loop!(
        AftiTrack,
        AftiTrackMpc<f64>,
        10,
        [0.0; 4],
        [0.0, 0.0, 0.0, -5.0],
        150,
        0.01
    );
    assert!(accepted > 150, "accepted {accepted}");
}

#[test]
fn fixed_path_refuses_what_it_cannot_certify() {
    let d = <HardDi as Tables<f64>>::DATA;
    let tab = <HardDi as Fixed<f64, 2, 20, 20>>::FIXED;
    let b = FixedBounds {
        lb: &HardDi::__MPC_LB0,
        ub: &HardDi::__MPC_UB0,
    };
    let mut fx = FixedState::<f64, 2, 20, 20>::new(&d, &tab, &[], &[]);
    let mut z = [0.0; 20];
    assert!(fixed::try_unconstrained(
        &tab,
        b,
        &mut fx,
        &[0.1, 0.0],
        &mut z
    ));
    for bad in [[f64::NAN, 0.0], [0.0, f64::INFINITY], [2e15, 0.0]] {
        assert!(
            !fixed::try_unconstrained(&tab, b, &mut fx, &bad, &mut z),
            "{bad:?}"
        );
    }
    // Far out: the input bound is met, so it is the QP's business.
    assert!(!fixed::try_unconstrained(
        &tab,
        b,
        &mut fx,
        &[30.0, 0.0],
        &mut z
    ));
    // The emitted step reports the non-finite state as an error and leaves U as it was.
    let mut c = HardDiMpc::<f64>::new();
    c.step(&[0.2, 0.0]).unwrap();
    let before = c.u_seq();
    assert!(c.step(&[f64::NAN, 0.0]).is_err());
    assert_eq!(c.u_seq(), before);
}

#[test]
fn fixed_path_in_f32_follows_f64() {
    // The same declaration in f32 (tables cast at compile time) along the f64 closed loop.
    let (mut c64, mut c32) = (HardDiRefMpc::<f64>::new(), HardDiRefMpc::<f32>::default());
    let tab = <HardDiRef as Fixed<f32, 2, 20, 20>>::FIXED;
    let d32 = <HardDiRef as Tables<f32>>::DATA;
    let mut fx = FixedState::<f32, 2, 20, 20>::new(&d32, &tab, &[0.0; 2], &[0.0]);
    let (lb32, ub32) = (
        HardDiRef::__MPC_LB0.map(|v| v as f32),
        HardDiRef::__MPC_UB0.map(|v| v as f32),
    );
    let b32 = FixedBounds {
        lb: &lb32,
        ub: &ub32,
    };
    let mut x = [3.0f64, 0.0];
    let mut accepted = 0;
    for k in 0..200 {
        let s64 = c64.step(&x).unwrap();
        let x32 = [x[0] as f32, x[1] as f32];
        let s32 = c32.step(&x32).unwrap();
        assert_eq!(s32.status, MpcStatus::Solved, "step {k}");
        assert!(
            (s32.u[0] as f64 - s64.u[0]).abs() <= 2e-3,
            "step {k}: f32 {} vs f64 {}",
            s32.u[0],
            s64.u[0]
        );
        let mut z = [0.0f32; 20];
        if fixed::try_unconstrained(&tab, b32, &mut fx, &x32, &mut z) {
            accepted += 1;
        }
        x = [x[0] + 0.1 * x[1] + 0.005 * s64.u[0], x[1] + 0.1 * s64.u[0]];
    }
    assert!(accepted > 100, "f32 fixed path accepted {accepted}");
}
