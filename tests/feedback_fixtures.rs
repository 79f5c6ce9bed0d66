//! Every derived quantity of the generated controllers against the independent reference
//! (tests/fixtures/feedback_linearization.json, computed with SymPy) at its sample points: f, g,
//! the relative degree, L_f^k h (the normal form), L_f^r h, the decoupling rows and det A, and
//! the law at v = 1/2; the two-link arm in both the general and the mechanical form.

#[path = "feedback_common.rs"]
mod common;
#[path = "feedback_models.rs"]
mod models;

use common::{eval, f64s, fixture, system};
use models::*;
use nalgebra::{SMatrix, SVector};
use serde_json::Value;

fn close(a: f64, b: f64, what: &str) {
    let tol = 1e-10 * (1.0 + b.abs());
    assert!((a - b).abs() <= tol, "{what}: generated {a}, reference {b}");
}

/// The interface every generated model shares, for one generic checker.
trait Generated<const N: usize, const M: usize, const Z: usize> {
    fn rdeg(&self) -> Vec<usize>;
    fn fx(&self, x: &SVector<f64, N>) -> SVector<f64, N>;
    fn gx(&self, x: &SVector<f64, N>) -> SMatrix<f64, N, M>;
    fn z(&self, x: &SVector<f64, N>) -> SVector<f64, Z>;
    fn b(&self, x: &SVector<f64, N>) -> SVector<f64, M>;
    fn a(&self, x: &SVector<f64, N>) -> SMatrix<f64, M, M>;
    fn law(&self, x: &SVector<f64, N>, v: &SVector<f64, M>) -> SVector<f64, M>;
}

macro_rules! generated {
    ($t:ty, $n:literal, $m:literal, $z:literal) => {
        impl Generated<$n, $m, $z> for $t {
            fn rdeg(&self) -> Vec<usize> {
                <$t>::RELATIVE_DEGREE.to_vec()
            }
            fn fx(&self, x: &SVector<f64, $n>) -> SVector<f64, $n> {
                self.f(x)
            }
            fn gx(&self, x: &SVector<f64, $n>) -> SMatrix<f64, $n, $m> {
                self.g(x)
            }
            fn z(&self, x: &SVector<f64, $n>) -> SVector<f64, $z> {
                self.normal_form(x)
            }
            fn b(&self, x: &SVector<f64, $n>) -> SVector<f64, $m> {
                self.lie_f_r(x)
            }
            fn a(&self, x: &SVector<f64, $n>) -> SMatrix<f64, $m, $m> {
                self.decoupling_matrix(x)
            }
            fn law(&self, x: &SVector<f64, $n>, v: &SVector<f64, $m>) -> SVector<f64, $m> {
                self.linearizing_control(x, v)
                    .expect("law defined at the sample point")
            }
        }
    };
}
generated!(PredatorPrey, 2, 1, 2);
generated!(Pendulum, 2, 1, 2);
generated!(Companion3, 3, 1, 3);
generated!(BallBeam, 4, 1, 3);
generated!(TwoLinkArm, 4, 2, 4);
generated!(TwoLinkArmMechanical, 4, 2, 4);

fn check<const N: usize, const M: usize, const Z: usize>(
    model: &dyn Generated<N, M, Z>,
    sys: &Value,
) {
    let name = sys["name"].as_str().unwrap();
    let states: Vec<String> = sys["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let params = sys["params"].as_object().unwrap();
    let outputs = sys["outputs"].as_array().unwrap();
    let r: Vec<usize> = outputs
        .iter()
        .map(|o| o["relative_degree"].as_u64().unwrap() as usize)
        .collect();
    assert_eq!(model.rdeg(), r, "{name}: relative degree");
    for (p, point) in sys["points"].as_array().unwrap().iter().enumerate() {
        let xv = f64s(point);
        let x = SVector::<f64, N>::from_column_slice(&xv);
        let env = |n: &str| -> f64 {
            if let Some(i) = states.iter().position(|s| s == n) {
                return xv[i];
            }
            params[n]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}: no value for {n}"))
        };
        let at = |what: &str| format!("{name} point {p} {what}");
        // f and g against the fixture's expressions.
        let f = model.fx(&x);
        for (i, fe) in sys["f"].as_array().unwrap().iter().enumerate() {
            close(
                f[i],
                eval(fe.as_str().unwrap(), &env),
                &at(&format!("f[{i}]")),
            );
        }
        let g = model.gx(&x);
        for (j, col) in sys["g"].as_array().unwrap().iter().enumerate() {
            for (i, ge) in col.as_array().unwrap().iter().enumerate() {
                close(
                    g[(i, j)],
                    eval(ge.as_str().unwrap(), &env),
                    &at(&format!("g[{i},{j}]")),
                );
            }
        }
        // Lie derivatives, b, A, per output.
        let z = model.z(&x);
        let b = model.b(&x);
        let a = model.a(&x);
        let mut k0 = 0;
        for (i, o) in outputs.iter().enumerate() {
            let lie = f64s(&o["lie_f_values"][p]);
            assert_eq!(lie.len(), r[i]);
            for (k, want) in lie.iter().enumerate() {
                close(z[k0 + k], *want, &at(&format!("L_f^{k} h{i}")));
                let expr = o["lie_f_expr"][k].as_str().unwrap();
                close(
                    z[k0 + k],
                    eval(expr, &env),
                    &at(&format!("L_f^{k} h{i} (expr)")),
                );
            }
            close(
                b[i],
                o["lie_f_r_values"][p].as_f64().unwrap(),
                &at(&format!("L_f^r h{i}")),
            );
            close(
                b[i],
                eval(o["lie_f_r_expr"].as_str().unwrap(), &env),
                &at("L_f^r h (expr)"),
            );
            let row = f64s(&o["decoupling_row_values"][p]);
            for (j, want) in row.iter().enumerate() {
                close(a[(i, j)], *want, &at(&format!("A[{i},{j}]")));
            }
            k0 += r[i];
        }
        close(
            match M {
                1 => a[(0, 0)],
                2 => a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)],
                _ => unreachable!("fixture systems have at most two inputs"),
            },
            eval(sys["decoupling_det_expr"].as_str().unwrap(), &env),
            &at("det A"),
        );
        // The law at v = 1/2.
        let v = SVector::<f64, M>::repeat(0.5);
        let u = model.law(&x, &v);
        let want = f64s(&sys["u_at_v_half"][p]);
        for j in 0..M {
            let tol = 1e-9 * (1.0 + want[j].abs());
            assert!(
                (u[j] - want[j]).abs() <= tol,
                "{}: u[{j}] = {} vs {}",
                at("law"),
                u[j],
                want[j]
            );
        }
    }
}

#[test]
fn predator_prey_matches_fixture() {
    check(&PredatorPrey, system(&fixture(), "PredatorPrey"));
}

#[test]
fn pendulum_matches_fixture() {
    check(&PENDULUM, system(&fixture(), "Pendulum"));
}

#[test]
fn companion_matches_fixture() {
    check(&COMPANION, system(&fixture(), "Companion3"));
}

#[test]
fn ball_beam_matches_fixture() {
    check(&BALL_BEAM, system(&fixture(), "BallBeam"));
    assert_eq!(BallBeam::ZERO_DYNAMICS, 1);
}

#[test]
fn two_link_arm_general_form_matches_fixture() {
    check(&ARM, system(&fixture(), "TwoLinkArm"));
}

#[test]
fn two_link_arm_mechanical_form_matches_fixture() {
    check(&ARM_MECH, system(&fixture(), "TwoLinkArm"));
    // M, C and g(q) themselves.
    let all = fixture();
    let sys = system(&all, "TwoLinkArm");
    let params = sys["params"].as_object().unwrap();
    let names = ["q1", "q2", "v1", "v2"];
    let text = |s: &str| -> Vec<Vec<String>> {
        // "[[a, b], [c, d]]" → rows of expressions (no nested brackets inside entries).
        s.trim()
            .trim_start_matches('[')
            .trim_end_matches(']')
            .split("], [")
            .map(|row| {
                let row = row.trim_matches(|c| c == '[' || c == ']');
                split_top(row)
            })
            .collect()
    };
    for point in sys["points"].as_array().unwrap() {
        let xv = f64s(point);
        let x = SVector::<f64, 4>::from_column_slice(&xv);
        let env = |n: &str| match names.iter().position(|s| *s == n) {
            Some(i) => xv[i],
            None => params[n].as_f64().unwrap(),
        };
        let m = ARM_MECH.mass_matrix(&x);
        let c = ARM_MECH.coriolis_matrix(&x);
        let g = ARM_MECH.gravity_vector(&x);
        let mt = text(sys["M"].as_str().unwrap());
        let ct = text(sys["C"].as_str().unwrap());
        let gt = text(sys["gvec"].as_str().unwrap());
        for i in 0..2 {
            for j in 0..2 {
                close(m[(i, j)], eval(&mt[i][j], &env), "M");
                close(c[(i, j)], eval(&ct[i][j], &env), "C");
            }
            close(g[i], eval(&gt[i][0], &env), "g(q)");
        }
    }
}

/// Splits at commas outside parentheses.
fn split_top(s: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut depth = 0;
    for ch in s.chars() {
        match ch {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' if depth == 0 => {
                out.push(String::new());
                continue;
            }
            _ => {}
        }
        out.last_mut().unwrap().push(ch);
    }
    out.into_iter().map(|s| s.trim().to_string()).collect()
}

#[test]
fn general_and_mechanical_forms_agree_everywhere() {
    // Pseudo-random states: the two declarations give the same model and the same law.
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    };
    for _ in 0..200 {
        let x = SVector::<f64, 4>::from_fn(|_, _| next());
        let v = SVector::<f64, 2>::from_fn(|_, _| next());
        let u = SVector::<f64, 2>::from_fn(|_, _| next());
        let d1 = ARM.dynamics(&x, &u);
        let d2 = ARM_MECH.dynamics(&x, &u);
        assert!((d1 - d2).norm() <= 1e-9 * (1.0 + d1.norm()), "{d1} vs {d2}");
        let l1 = ARM.linearizing_control(&x, &v).unwrap();
        let l2 = ARM_MECH.linearizing_control(&x, &v).unwrap();
        assert!((l1 - l2).norm() <= 1e-9 * (1.0 + l1.norm()), "{l1} vs {l2}");
        assert!((ARM.normal_form(&x) - ARM_MECH.normal_form(&x)).norm() <= 1e-12);
    }
}
