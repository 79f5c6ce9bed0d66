//! The four benchmark problems of `tests/fixtures/mpc_benchmarks.json` compiled by
//! `#[linear_mpc]` (data copied from the fixture into the declarations; masses and AFTI-16 from
//! their continuous models through the compile-time ZOH), against the fixture's first-step
//! optima U, cond(H) and 15-step closed loops (cvxopt at 1e-11), with the embedded dense solver
//! and with clarabel on the emitted QP data.
#![allow(clippy::excessive_precision)]

use mpc::controller::MpcStatus;
use serde_json::Value;

// The benchmark controllers, declared once for this test and `examples/bench_step.rs`.
#[path = "mpc_qp_parts.rs"]
mod qp_parts;
use qp_parts::qp_parts;
#[path = "../examples/bench_models/mod.rs"]
mod bench_models;
use bench_models::{
    Afti16, Afti16Mpc, DoubleIntegrator, DoubleIntegratorMpc, Masses, MassesMpc, Quadrotor,
    QuadrotorMpc,
};

fn fixture() -> Vec<Value> {
    let v: Value = serde_json::from_str(include_str!("fixtures/mpc_benchmarks.json")).unwrap();
    v.as_array().unwrap().clone()
}

fn problem(name: &str) -> Value {
    fixture().into_iter().find(|p| p["name"] == name).unwrap()
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Runs the first steps and the 15-step closed loop of one problem with the dense solver.
macro_rules! check_problem {
    ($ctrl:ty, $plant:ty, $name:expr) => {{
        let p = problem($name);
        const NX: usize = <$plant>::NX;
        // cond(H) from the compile-time constant.
        let cond = p["reference_first_step"][0]["cond_H"].as_f64().unwrap();
        assert!(
            (<$plant>::COND_H - cond).abs() <= 1e-6 * cond,
            "{}: cond(H) {} vs {}",
            $name,
            <$plant>::COND_H,
            cond
        );
        for case in p["reference_first_step"].as_array().unwrap() {
            let x0: [f64; NX] = vecf(&case["x0"]).try_into().unwrap();
            let mut c = <$ctrl>::new();
            let s = c.step(&x0).unwrap();
            assert_eq!(s.status, MpcStatus::Solved, "{}", $name);
            let d = max_diff(&c.u_seq(), &vecf(&case["U"]));
            assert!(d <= 1e-6, "{}: first-step U differs by {d:e}", $name);
        }
        // Closed loop: x(k+1) = A x(k) + B u(k) with the fixture's A, B.
        let a = p["A"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(vecf)
            .collect::<Vec<_>>();
        let b = p["B"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(vecf)
            .collect::<Vec<_>>();
        let m = <$plant>::NU;
        let mut c = <$ctrl>::new();
        let cl = p["closed_loop_15"].as_array().unwrap();
        let mut x: [f64; NX] = vecf(&cl[0]["x"]).try_into().unwrap();
        for (k, rec) in cl.iter().enumerate() {
            let dx = max_diff(&x, &vecf(&rec["x"]));
            let scale = vecf(&rec["x"]).iter().fold(1.0f64, |s, v| s.max(v.abs()));
            assert!(
                dx <= 1e-6 * scale,
                "{}: closed-loop x({k}) differs by {dx:e}",
                $name
            );
            let s = c.step(&x).unwrap();
            assert_eq!(s.status, MpcStatus::Solved);
            let du = max_diff(&s.u, &vecf(&rec["u"]));
            assert!(
                du <= 1e-6,
                "{}: closed-loop u({k}) differs by {du:e}",
                $name
            );
            let mut next = [0.0; NX];
            for i in 0..NX {
                for j in 0..NX {
                    next[i] += a[i * NX + j] * x[j];
                }
                for j in 0..m {
                    next[i] += b[i * m + j] * s.u[j];
                }
            }
            x = next;
        }
    }};
}

#[test]
fn double_integrator_matches_the_fixture() {
    check_problem!(DoubleIntegratorMpc, DoubleIntegrator, "double_integrator");
}

#[test]
fn quadrotor_matches_the_fixture() {
    check_problem!(QuadrotorMpc, Quadrotor, "quadrotor");
}

#[test]
fn afti16_matches_the_fixture() {
    check_problem!(Afti16Mpc, Afti16, "afti16");
}

#[test]
fn oscillating_masses_match_the_fixture() {
    // 90 variables and 720 state-bound rows: run on a thread with room for the controller.
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| check_problem!(MassesMpc, Masses, "oscillating_masses"))
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn compile_time_tables_are_consts() {
    const _: () = assert!(DoubleIntegrator::N_VAR == 50 && DoubleIntegrator::NX == 2);
    const _: () = assert!(Masses::N_INEQ == 720);
    const _: () = assert!(DoubleIntegrator::H[0] > 0.0);
    // Continuous models were discretised at compile time: compare with the fixture's A.
    let a = problem("afti16")["A"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(vecf)
        .collect::<Vec<_>>();
    assert!(max_diff(&Afti16::A, &a) <= 1e-12);
}

/// Solves the emitted QP data of one problem with clarabel (tolerances 1e-12) at each fixture
/// x0 and compares with the fixture's U: the tables themselves are right, independently of
/// the dense solver.
macro_rules! check_clarabel {
    ($plant:ty, $name:expr) => {{
        use mpc::qp::clarabel::ClarabelQp;
        use mpc::qp::{QpSettings, QpSolver, QpStatus, QpStep};
        let p = problem($name);
        type P = $plant;
        let (ineq, eq, bnd) = qp_parts::<P>();
        let (n, np, nz) = (P::NX, P::NP, P::N_VAR);
        let x_r = vecf(&p["x_r"]);
        for case in p["reference_first_step"].as_array().unwrap() {
            let x0 = vecf(&case["x0"]);
            // p = [x0; x_r; u_r = 0] for problems with a reference, else [x0].
            let mut par = vec![0.0; np];
            par[..n].copy_from_slice(&x0);
            if np > n {
                par[n..2 * n].copy_from_slice(&x_r);
            }
            let aff = |m: &[f64], c: &[f64], rows: usize| -> Vec<f64> {
                (0..rows)
                    .map(|i| (0..np).map(|j| m[i * np + j] * par[j]).sum::<f64>() + c[i])
                    .collect()
            };
            let f = aff(&P::__MPC_F_P, &P::__MPC_F0, nz);
            let v = aff(ineq.v_p, ineq.v0, P::N_INEQ);
            let step = QpStep::new(&f).ineq(&v).bounds(bnd.lb, bnd.ub);
            let mut qp = ClarabelQp::new(
                P::QP_DIMS,
                &P::H,
                eq.g,
                ineq.w,
                &step,
                QpSettings::clarabel_tight(),
            )
            .unwrap();
            let mut z = vec![0.0; nz];
            let info = qp.solve(&step, &mut z).unwrap();
            assert_eq!(info.status, QpStatus::Solved, "{}", $name);
            let d = max_diff(&z, &vecf(&case["U"]));
            assert!(
                d <= 1e-6,
                "{}: clarabel on the emitted QP differs by {d:e}",
                $name
            );
        }
    }};
}

#[test]
fn emitted_qp_data_solved_by_clarabel_match_the_fixture() {
    check_clarabel!(DoubleIntegrator, "double_integrator");
    check_clarabel!(Quadrotor, "quadrotor");
    check_clarabel!(Afti16, "afti16");
    check_clarabel!(Masses, "oscillating_masses");
}

/// Run-time synthesis (`build_plain`, used for models with parameters) against compile-time
/// synthesis on the oscillating masses: every table equal.
#[test]
fn run_time_synthesis_equals_compile_time_synthesis() {
    use mpc::__private::controller::{
        PlainSpec, PlainTables, PlainTerminal, build_plain, plain_work_len,
    };
    type P = Masses;
    let (ineq, _, bnd) = qp_parts::<P>();
    let p = problem("oscillating_masses");
    let flat = |v: &Value| {
        v.as_array()
            .unwrap()
            .iter()
            .flat_map(vecf)
            .collect::<Vec<_>>()
    };
    let (n, m, nh) = (P::NX, P::NU, P::HORIZON);
    let (nz, m_in) = (P::N_VAR, P::N_INEQ);
    let (a_c, b_c, q, r, pt) = (
        flat(&p["Ac"]),
        flat(&p["Bc"]),
        flat(&p["Q"]),
        flat(&p["R"]),
        flat(&p["P"]),
    );
    let (x_min, x_max, u_min, u_max) = (
        vecf(&p["x_min"]),
        vecf(&p["x_max"]),
        vecf(&p["u_min"]),
        vecf(&p["u_max"]),
    );
    let spec = PlainSpec {
        nx: n,
        nu: m,
        horizon: nh,
        a_c: &a_c,
        b_c: &b_c,
        ts: 0.5,
        q: &q,
        r: &r,
        terminal: PlainTerminal::Given(&pt),
        c: &[],
        ny: 0,
        x_min: &x_min,
        x_max: &x_max,
        y_min: &[],
        y_max: &[],
        u_min: &u_min,
        u_max: &u_max,
    };
    let z = |len: usize| vec![0.0; len];
    let (mut a, mut b, mut pp, mut h, mut linv) =
        (z(n * n), z(n * m), z(n * n), z(nz * nz), z(nz * nz));
    let (mut f_p, mut k_p, mut w, mut wk_p) = (z(nz * n), z(nz * n), z(m_in * nz), z(m_in * n));
    let (mut v_p, mut v0, mut lb, mut ub) = (z(m_in * n), z(m_in), z(nz), z(nz));
    let mut work = z(plain_work_len(n, m, nh));
    let mut out = PlainTables {
        a: &mut a,
        b: &mut b,
        p: &mut pp,
        h: &mut h,
        linv: &mut linv,
        f_p: &mut f_p,
        k_p: &mut k_p,
        w: &mut w,
        wk_p: &mut wk_p,
        v_p: &mut v_p,
        v0: &mut v0,
        lb: &mut lb,
        ub: &mut ub,
    };
    build_plain(&spec, &mut out, &mut work).unwrap();
    let rel = |x: &[f64], y: &[f64]| {
        let s = y.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        max_diff(x, y) / s
    };
    for (name, ours, theirs) in [
        ("A", &a[..], &P::A[..]),
        ("B", &b, &P::B),
        ("H", &h, &P::H),
        ("LINV", &linv, &P::__MPC_LINV),
        ("F_X", &f_p, &P::F_X),
        ("K", &k_p, &P::K),
        ("W", &w, ineq.w),
        ("WK_P", &wk_p, ineq.wk_p),
        ("V_P", &v_p, ineq.v_p),
        ("V0", &v0, ineq.v0),
        ("LB", &lb, bnd.lb),
        ("UB", &ub, bnd.ub),
    ] {
        let d = rel(ours, theirs);
        assert!(d <= 1e-12, "{name}: relative difference {d:e}");
    }
}
