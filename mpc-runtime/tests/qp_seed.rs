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
