//! The seed's two-dimensional QP (2.120)–(2.126), against `tests/fixtures/seed_examples.json`.

use mpc_runtime::qp::dense::{self, DenseQp, DenseSolver};
use mpc_runtime::qp::{QpDims, QpSettings, QpSolver, QpStatus, QpStep};
use serde_json::Value;

fn fixture() -> Value {
    let s = include_str!("../../tests/fixtures/seed_examples.json");
    serde_json::from_str(s).unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat_of(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().flat_map(vec_of).collect()
}

/// Solves the seed QP with the dense solver, with optional equality / inequality rows.
fn dense_solve(g: &[f64], q: &[f64], w: &[f64], v: &[f64]) -> (Vec<f64>, QpStatus) {
    let fx = fixture();
    let h = mat_of(&fx["qp_2d"]["H"]);
    let f = vec_of(&fx["qp_2d"]["F"]);
    let dims = QpDims::new(2).with_eq(q.len()).with_ineq(v.len());
    let mut linv = vec![0.0; dense::factor_len(2)];
    dense::inverse_factor(&h, 2, &mut linv).unwrap();
    let qp = DenseQp::new(dims, &linv, g, w).unwrap();
    let mut work = vec![0.0; dense::work_len(dims)];
    let mut iwork = vec![0; dense::iwork_len(dims)];
    let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
    let mut z = [0.0; 2];
    let info = s.solve(&QpStep::new(&f).eq(q).ineq(v), &mut z).unwrap();
    (z.to_vec(), info.status)
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn dense_seed_four_answers() {
    let fx = &fixture()["qp_2d"];
    let (z, st) = dense_solve(&[], &[], &[], &[]);
    assert_eq!(st, QpStatus::Solved);
    assert!(close(&z, &vec_of(&fx["unconstrained"]), 1e-12), "{z:?}");
    let (z, st) = dense_solve(&[1.0, 1.0], &[2.0], &[], &[]);
    assert_eq!(st, QpStatus::Solved);
    assert!(
        close(&z, &vec_of(&fx["equality_z1_plus_z2_eq_2"]), 1e-12),
        "{z:?}"
    );
    let (z, st) = dense_solve(&[], &[], &[1.0, 1.0], &[2.0]);
    assert_eq!(st, QpStatus::Solved);
    assert!(
        close(&z, &vec_of(&fx["inequality_z1_plus_z2_le_2"]), 1e-12),
        "{z:?}"
    );
    let (z, st) = dense_solve(&[], &[], &[1.0, 1.0], &[-6.0]);
    assert_eq!(st, QpStatus::Solved);
    assert!(
        close(&z, &vec_of(&fx["inequality_z1_plus_z2_le_minus_6"]), 1e-12),
        "{z:?}"
    );
}

#[cfg(feature = "clarabel")]
fn clarabel_solve(g: &[f64], q: &[f64], w: &[f64], v: &[f64]) -> (Vec<f64>, QpStatus) {
    use mpc_runtime::qp::clarabel::ClarabelQp;
    let fx = fixture();
    let h = mat_of(&fx["qp_2d"]["H"]);
    let f = vec_of(&fx["qp_2d"]["F"]);
    let dims = QpDims::new(2).with_eq(q.len()).with_ineq(v.len());
    let step = QpStep::new(&f).eq(q).ineq(v);
    let mut s = ClarabelQp::new(dims, &h, g, w, &step, QpSettings::clarabel_tight()).unwrap();
    let mut z = [0.0; 2];
    let info = s.solve(&step, &mut z).unwrap();
    (z.to_vec(), info.status)
}

#[cfg(feature = "clarabel")]
#[test]
fn clarabel_seed_four_answers() {
    let fx = &fixture()["qp_2d"];
    type Case<'a> = (&'a [f64], &'a [f64], &'a [f64], &'a [f64], &'a str);
    let cases: [Case; 4] = [
        (&[], &[], &[], &[], "unconstrained"),
        (&[1.0, 1.0], &[2.0], &[], &[], "equality_z1_plus_z2_eq_2"),
        (&[], &[], &[1.0, 1.0], &[2.0], "inequality_z1_plus_z2_le_2"),
        (
            &[],
            &[],
            &[1.0, 1.0],
            &[-6.0],
            "inequality_z1_plus_z2_le_minus_6",
        ),
    ];
    for (g, q, w, v, key) in cases {
        let (z, st) = clarabel_solve(g, q, w, v);
        assert_eq!(st, QpStatus::Solved, "{key}");
        assert!(close(&z, &vec_of(&fx[key]), 1e-8), "{key}: {z:?}");
    }
}

#[test]
fn dense_seed_in_f32() {
    let h = [2.0f32, 0.0, 0.0, 20.0];
    let f = [4.0f32, 60.0];
    let dims = QpDims::new(2).with_ineq(1);
    let mut linv = [0.0f32; 4];
    dense::inverse_factor(&h, 2, &mut linv).unwrap();
    let w = [1.0f32, 1.0];
    let qp = DenseQp::new(dims, &linv, &[], &w).unwrap();
    let mut work = [0.0f32; dense::work_len(QpDims::new(2).with_ineq(1))];
    let mut iwork = [0usize; dense::iwork_len(QpDims::new(2).with_ineq(1))];
    let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
    let mut z = [0.0f32; 2];
    let info = s.solve(&QpStep::new(&f).ineq(&[-6.0]), &mut z).unwrap();
    assert_eq!(info.status, QpStatus::Solved);
    assert!(
        (z[0] + 2.909_091).abs() < 1e-5 && (z[1] + 3.090_909).abs() < 1e-5,
        "{z:?}"
    );
    assert_eq!(s.active_set(), &[0]);
    // Multiplier of z1 + z2 ≤ −6: Hz + F = −λ·(1, 1) → λ = −(2 z1 + 4).
    assert!((s.multipliers()[0] - (-(2.0 * z[0] + 4.0))).abs() < 1e-4);
}

#[test]
fn dense_rejects_bad_setup() {
    use mpc_runtime::qp::QpError;
    let mut linv = [0.0; 4];
    assert_eq!(
        dense::inverse_factor(&[1.0, 0.0, 0.0, -1.0], 2, &mut linv),
        Err(QpError::NotPositiveDefinite)
    );
    assert_eq!(
        dense::inverse_factor(&[1.0, 0.5, 0.0, 1.0], 2, &mut linv),
        Err(QpError::NotSymmetric)
    );
    assert_eq!(
        dense::inverse_factor(&[1.0, f64::NAN, f64::NAN, 1.0], 2, &mut linv),
        Err(QpError::NonFiniteData)
    );
    assert!(matches!(
        dense::inverse_factor(&[1.0; 3], 2, &mut linv),
        Err(QpError::Dimension { what: "h", .. })
    ));
    dense::inverse_factor(&[2.0, 0.0, 0.0, 20.0], 2, &mut linv).unwrap();
    let dims = QpDims::new(2).with_ineq(1);
    assert!(matches!(
        DenseQp::new(dims, &linv, &[], &[1.0]),
        Err(QpError::Dimension { what: "w", .. })
    ));
    let qp = DenseQp::new(dims, &linv, &[], &[1.0, 1.0]).unwrap();
    let mut work = vec![0.0; dense::work_len(dims) - 1];
    let mut iwork = vec![0; dense::iwork_len(dims)];
    assert!(DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).is_err());
    let mut work = vec![0.0; dense::work_len(dims)];
    let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
    let mut z = [0.0; 2];
    assert!(
        s.solve(&QpStep::new(&[1.0, 2.0]), &mut z).is_err(),
        "missing v"
    );
}
