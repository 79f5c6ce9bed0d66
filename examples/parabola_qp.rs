//! The seed's parabola example (2.120)–(2.126): P(z) = (z1 + 2)² + 10(z2 + 3)², i.e. the QP
//! (2.116) with H = diag(2, 20) and F = (4, 60) (2.123), solved unconstrained, with the equality
//! z1 + z2 = 2 (2.124), and with the inequalities z1 + z2 ≤ 2 (2.126, inactive) and
//! z1 + z2 ≤ −6 (active) — by the embedded dense solver and, with feature `clarabel`, by Clarabel.
//!
//! Run: `cargo run --example parabola_qp`

use mpc::qp::dense::{self, DenseQp, DenseSolver};
use mpc::qp::{QpDims, QpError, QpSettings, QpSolver, QpStep};

const H: [f64; 4] = [2.0, 0.0, 0.0, 20.0];
const F: [f64; 2] = [4.0, 60.0];
const ROW: [f64; 2] = [1.0, 1.0];

/// P(z) of (2.121), with the constant 94 the QP drops.
fn parabola(z: &[f64; 2]) -> f64 {
    (z[0] + 2.0).powi(2) + 10.0 * (z[1] + 3.0).powi(2)
}

fn solve(
    name: &str,
    dims: QpDims,
    g: &[f64],
    w: &[f64],
    step: QpStep<'_, f64>,
) -> Result<(), QpError> {
    let mut linv = [0.0; dense::factor_len(2)];
    dense::inverse_factor(&H, 2, &mut linv)?;
    let qp = DenseQp::new(dims, &linv, g, w)?;
    let mut work = vec![0.0; dense::work_len(dims)];
    let mut iwork = vec![0; dense::iwork_len(dims)];
    let mut solver = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense())?;
    let mut z = [0.0; 2];
    let info = solver.solve(&step, &mut z)?;
    println!(
        "{name:<28} dense:    z = ({:>9.6}, {:>9.6})  P(z) = {:>9.5}  {:?}, {} active",
        z[0],
        z[1],
        parabola(&z),
        info.status,
        info.active
    );
    #[cfg(feature = "clarabel")]
    {
        let mut c = mpc::qp::clarabel::ClarabelQp::new(
            dims,
            &H,
            g,
            w,
            &step,
            QpSettings::clarabel_tight(),
        )?;
        let info = c.solve(&step, &mut z)?;
        println!(
            "{:<28} clarabel: z = ({:>9.6}, {:>9.6})  P(z) = {:>9.5}  {:?}, {} iterations",
            "",
            z[0],
            z[1],
            parabola(&z),
            info.status,
            info.iterations
        );
    }
    Ok(())
}

fn main() -> Result<(), QpError> {
    println!("min ½zᵀHz + Fᵀz, H = diag(2, 20), F = (4, 60)  (2.123)");
    solve("unconstrained", QpDims::new(2), &[], &[], QpStep::new(&F))?;
    solve(
        "z1 + z2 = 2     (2.124)",
        QpDims::new(2).with_eq(1),
        &ROW,
        &[],
        QpStep::new(&F).eq(&[2.0]),
    )?;
    solve(
        "z1 + z2 ≤ 2     (2.126)",
        QpDims::new(2).with_ineq(1),
        &[],
        &ROW,
        QpStep::new(&F).ineq(&[2.0]),
    )?;
    solve(
        "z1 + z2 ≤ −6",
        QpDims::new(2).with_ineq(1),
        &[],
        &ROW,
        QpStep::new(&F).ineq(&[-6.0]),
    )?;
    Ok(())
}
