//! Rows pruned for a declared box of states (`x0_min`, `x0_max`; `controller::prune`): the
//! state and output rows the simple input bounds imply for every x(0) in the box are proved at
//! compile time and left out of the steps whose state lies in the box.
//!
//! - The proof prunes rows (the double integrator's early position and velocity rows) and
//!   keeps the others.
//! - A controller with the box steps exactly as the same declaration without it (status and
//!   whole U to 1e-9) on random states in the box, along closed loops that leave the box
//!   (then nothing is pruned), with soft output bounds, on a linearised model (the box
//!   absolute, the proof in deviations), and in `f32` (to 1e-4).
//! - Limits changed at run time re-check the proof: a bound tightened until a pruned row can be
//!   active gives the full controller's answers (a proof kept stale would give others).
//!
//! `cargo test --test mpc_prune -- --nocapture`

#[path = "support/plants.rs"]
mod plants;
use plants::{Rng, di, osc, pendulum};

use mpc::controller::MpcStatus;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-3.0, -0.5], x_max = [3.0, 0.5],
    x0_min = [-2.0, -0.3], x0_max = [2.0, 0.3],
)]
pub struct Boxed;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 20,
    u_min = [-1.0], u_max = [1.0], x_min = [-3.0, -0.5], x_max = [3.0, 0.5],
)]
pub struct Full;

// Soft output bounds (a slack per channel, bounded below by 0) and a reference.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.1, 0.98]], b = [[0.0], [0.1]], c = [[1.0, 0.5]],
    q = diag(1.0, 0.1), r = [[0.05]], horizon = 12,
    u_min = [-2.0], u_max = [2.0], y_min = [-1.0], y_max = [1.2], x_ref = [0.5, 0.0],
    soft_penalty = 100.0, x0_min = [-0.5, -0.5], x0_max = [0.8, 0.5],
)]
pub struct SoftBoxed;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [-0.1, 0.98]], b = [[0.0], [0.1]], c = [[1.0, 0.5]],
    q = diag(1.0, 0.1), r = [[0.05]], horizon = 12,
    u_min = [-2.0], u_max = [2.0], y_min = [-1.0], y_max = [1.2], x_ref = [0.5, 0.0],
    soft_penalty = 100.0,
)]
pub struct SoftFull;

// A linearised model (deviations from x* = (1, 0), u* = 9.81 sin 1): the box is absolute.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
    operating_point = [1.0, 0.0], operating_input = [8.254830360965467],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30,
    u_min = [-20.0], u_max = [20.0], x_min = [0.0, -3.0], x_max = [2.0, 3.0],
    x0_min = [0.6, -1.0], x0_max = [1.4, 1.0])]
pub struct HeldBoxed;

#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -9.81 * x1.sin()], g = [0.0, 1.0], output = [x1],
    operating_point = [1.0, 0.0], operating_input = [8.254830360965467],
    poles = [-2.0, -3.0],
)]
#[mpc::linear_mpc(sample_time = 0.05, q = diag(10.0, 1.0), r = [[0.1]], horizon = 30,
    u_min = [-20.0], u_max = [20.0], x_min = [0.0, -3.0], x_max = [2.0, 3.0])]
pub struct HeldFull;

fn pruned_count(marks: &[bool]) -> usize {
    marks.iter().filter(|m| **m).count()
}

#[test]
fn the_box_prunes_the_rows_the_input_bounds_imply() {
    let (pruned, rows) = (
        pruned_count(&Boxed::__MPC_PRUNED),
        Boxed::__MPC_PRUNED.len(),
    );
    println!("double integrator: {pruned} of {rows} rows pruned");
    assert_eq!(rows, 80, "x_min/x_max on two states over 20 stages");
    // Rows per stage: x1 ≤, −x1 ≤, x2 ≤, −x2 ≤. Stage 1's velocity: |v(0) + 0.1u| ≤ 0.4 < 0.5,
    // stage 2's can reach 0.5; the position |p(k)| ≤ 2 + 0.03k + 0.005k² stays below 3 up to
    // stage 11.
    let marks = &Boxed::__MPC_PRUNED;
    assert!(marks[..4].iter().all(|m| *m), "stage 1");
    assert!(!marks[6] && !marks[7], "stage 2's velocity");
    assert!(
        (1..11).all(|k| marks[4 * k] && marks[4 * k + 1]),
        "positions"
    );
    assert!(!marks[4 * 11] && !marks[4 * 19], "late positions");
    assert_eq!(pruned, 24);
    let held = pruned_count(&HeldBoxed::__MPC_PRUNED);
    println!(
        "linearised pendulum: {held} of {} rows pruned",
        HeldBoxed::__MPC_PRUNED.len()
    );
    assert!(held > 0);
    // In deviations from x* = (1, 0): the box [0.6, 1.4] × [−1, 1] is [−0.4, 0.4] × [−1, 1].
    assert_eq!(HeldBoxed::__MPC_X0_LO, [-0.4, -1.0]);
    let soft = pruned_count(&SoftBoxed::__MPC_PRUNED);
    println!(
        "soft outputs: {soft} of {} rows pruned",
        SoftBoxed::__MPC_PRUNED.len()
    );
    assert!(soft > 0);
}

/// Both controllers step from the same states (the plant driven by `full`); returns the largest
/// |ΔU| and how many steps had an active constraint.
macro_rules! lockstep {
    ($boxed:expr, $full:expr, $x0:expr, $plant:expr, $steps:expr, $noise:expr, $rng:expr) => {{
        let (mut a, mut b) = ($boxed, $full);
        let mut x: [f64; 2] = $x0;
        let (mut worst, mut active) = (0.0f64, 0usize);
        for k in 0..$steps {
            let (sa, sb) = (a.step(&x).unwrap(), b.step(&x).unwrap());
            assert_eq!(sa.status, sb.status, "step {k} at {x:?}");
            let (ua, ub) = (a.u_seq(), b.u_seq());
            for (p, q) in ua.iter().zip(&ub) {
                let d = (p - q).abs();
                worst = worst.max(d);
                assert!(
                    d <= 1e-9 * (1.0 + q.abs()),
                    "step {k} at {x:?}: {ua:?} vs {ub:?}"
                );
            }
            active += (sb.iterations > 0) as usize;
            x = ($plant)(x, sb.u[0]);
            x[0] += $noise * $rng.uni(-1.0, 1.0);
            x[1] += $noise * $rng.uni(-1.0, 1.0);
        }
        (worst, active)
    }};
}

#[test]
fn pruned_steps_equal_full_steps() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut worst, mut active) = (0.0f64, 0);
    // Random states in the box (cold and warm starts) and loops from them.
    for _ in 0..60 {
        let x0 = [rng.uni(-2.0, 2.0), rng.uni(-0.3, 0.3)];
        let (w, a) = lockstep!(BoxedMpc::new(), FullMpc::new(), x0, di, 30, 0.02, rng);
        worst = worst.max(w);
        active += a;
    }
    // Loops that leave the box (|x| up to 2.9 and 0.5): those steps prune nothing.
    for x0 in [[2.9, 0.45], [-2.9, -0.45], [2.5, -0.5], [0.0, 0.5]] {
        let (w, a) = lockstep!(BoxedMpc::new(), FullMpc::new(), x0, di, 60, 0.05, rng);
        worst = worst.max(w);
        active += a;
    }
    let (w, a) = lockstep!(
        SoftBoxedMpc::new(),
        SoftFullMpc::new(),
        [0.7, 0.4],
        osc,
        80,
        0.05,
        rng
    );
    worst = worst.max(w);
    active += a;
    // The linearised pendulum, from inside its (absolute) box and from outside it.
    for x0 in [[1.35, 0.9], [0.65, -0.9], [1.9, 2.5]] {
        let (w, a) = lockstep!(
            HeldBoxedMpc::new(),
            HeldFullMpc::new(),
            x0,
            pendulum,
            60,
            0.02,
            rng
        );
        worst = worst.max(w);
        active += a;
    }
    println!("max |ΔU| = {worst:.1e} over the loops, {active} constrained steps");
    assert!(active > 300, "{active}");
}

#[test]
fn f32_pruned_steps_equal_full_steps() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let mut worst = 0.0f32;
    for _ in 0..30 {
        let (mut a, mut b) = (BoxedMpc::<f32>::default(), FullMpc::<f32>::default());
        let mut x = [rng.uni(-2.0, 2.0) as f32, rng.uni(-0.3, 0.3) as f32];
        for _ in 0..30 {
            let (sa, sb) = (a.step(&x).unwrap(), b.step(&x).unwrap());
            assert_eq!(sa.status, sb.status);
            for (p, q) in a.u_seq().iter().zip(&b.u_seq()) {
                worst = worst.max((p - q).abs());
            }
            let xn = di([x[0] as f64, x[1] as f64], sb.u[0] as f64);
            x = [xn[0] as f32, xn[1] as f32];
        }
    }
    println!("f32: max |ΔU| = {worst:.1e}");
    assert!(worst <= 1e-4, "{worst}");
}

#[test]
fn changed_limits_recheck_the_proof() {
    // Velocity bound 0.5 → 0.25: stage 1's velocity rows, pruned for 0.5, can now be active.
    let tighten = |a: &mut BoxedMpc, b: &mut FullMpc| {
        a.set_state_bounds(&[-3.0, -0.25], &[3.0, 0.25]).unwrap();
        b.set_state_bounds(&[-3.0, -0.25], &[3.0, 0.25]).unwrap();
    };
    let (mut a, mut b) = (BoxedMpc::new(), FullMpc::new());
    tighten(&mut a, &mut b);
    // Behind the origin and moving towards it at 0.3: the plan would speed up, the new bound
    // brakes the first move (v(1) = 0.3 + 0.1u(0) ≤ 0.25).
    let x = [-2.0, 0.3];
    let (sa, sb) = (a.step(&x).unwrap(), b.step(&x).unwrap());
    assert_eq!(
        (sa.status, sb.status),
        (MpcStatus::Solved, MpcStatus::Solved)
    );
    let (ua, ub) = (a.u_seq(), b.u_seq());
    for (p, q) in ua.iter().zip(&ub) {
        assert!((p - q).abs() <= 1e-9 * (1.0 + q.abs()), "{ua:?} vs {ub:?}");
    }
    let x1 = di(x, ub[0]);
    assert!(
        (x1[1] - 0.25).abs() < 1e-9,
        "stage 1's velocity row active: {x1:?}"
    );
    // Loops under the new bounds, then with the declared ones restored (the proof holds again).
    let mut rng = Rng(7);
    let (w, active) = lockstep!(a, b, [-2.0, 0.3], di, 60, 0.02, rng);
    assert!(w <= 1e-9 && active > 0);
    let (mut a, mut b) = (BoxedMpc::new(), FullMpc::new());
    tighten(&mut a, &mut b);
    a.set_state_bounds(&[-3.0, -0.5], &[3.0, 0.5]).unwrap();
    b.set_state_bounds(&[-3.0, -0.5], &[3.0, 0.5]).unwrap();
    let (w, _) = lockstep!(a, b, [-2.0, 0.3], di, 60, 0.02, rng);
    assert!(w <= 1e-9);
    // Looser input bounds: the proof fails for rows it held for; still the same answers.
    let (mut a, mut b) = (BoxedMpc::new(), FullMpc::new());
    a.set_input_bounds(&[-3.0], &[3.0]).unwrap();
    b.set_input_bounds(&[-3.0], &[3.0]).unwrap();
    let (w, active) = lockstep!(a, b, [-2.0, 0.3], di, 60, 0.02, rng);
    assert!(w <= 1e-9 && active > 0);
}

/// Random limit changes along warm-started loops (some keep the proof, some break it, some
/// restore it), random states in and out of the box, every third step of the boxed controller
/// through `step_until`: it gives the full one's status and U (1e-9) at every step.
#[test]
fn random_limit_changes_keep_pruned_steps_equal() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let (mut a, mut b) = (BoxedMpc::new(), FullMpc::new());
    let mut x = [0.0f64, 0.0];
    let (mut steps, mut active, mut changes) = (0, 0, 0);
    for k in 0..3000 {
        if k % 25 == 0 {
            changes += 1;
            let u = rng.uni(0.3, 2.0);
            let (p, v) = (rng.uni(1.5, 4.0), rng.uni(0.2, 0.8));
            let r = |c: &mut BoxedMpc, d: &mut FullMpc| -> Result<(), mpc::controller::MpcError> {
                c.set_input_bounds(&[-u], &[u])?;
                d.set_input_bounds(&[-u], &[u])?;
                c.set_state_bounds(&[-p, -v], &[p, v])?;
                d.set_state_bounds(&[-p, -v], &[p, v])
            };
            r(&mut a, &mut b).unwrap();
            x = [rng.uni(-2.2, 2.2), rng.uni(-0.35, 0.35)];
        }
        // Every third step through `step_until` (Goldfarb–Idnani alone, never stopped here).
        let (sa, sb) = if k % 3 == 0 {
            let mut go = || false;
            (a.step_until(&x, &mut go).unwrap(), b.step(&x).unwrap())
        } else {
            (a.step(&x).unwrap(), b.step(&x).unwrap())
        };
        assert_eq!(sa.status, sb.status, "step {k} at {x:?}");
        let (ua, ub) = (a.u_seq(), b.u_seq());
        for (p, q) in ua.iter().zip(&ub) {
            assert!(
                (p - q).abs() <= 1e-9 * (1.0 + q.abs()),
                "step {k} at {x:?}: {ua:?} vs {ub:?}"
            );
        }
        steps += 1;
        active += (sb.iterations > 0) as usize;
        x = di(x, sb.u[0]);
        x[0] += 0.05 * rng.uni(-1.0, 1.0);
        x[1] += 0.05 * rng.uni(-1.0, 1.0);
    }
    println!("{steps} steps, {active} constrained, {changes} limit changes");
    assert!(active > 500, "{active}");
}
