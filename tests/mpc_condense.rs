//! Compile-time numerics against the independent references in `tests/fixtures/`: condensed
//! matrices (2.130)–(2.136) in both indexings, and zero-order hold against SciPy's expm.

use mpc::__private::condense::{self, Indexing};
use mpc::__private::zoh;
use serde_json::Value;

fn fixture(name: &str) -> Value {
    let s = match name {
        "seed" => include_str!("fixtures/seed_examples.json"),
        _ => include_str!("fixtures/mpc_benchmarks.json"),
    };
    serde_json::from_str(s).unwrap()
}

fn mat(v: &Value) -> (usize, usize, Vec<f64>) {
    let rows = v.as_array().unwrap();
    let cols = rows[0].as_array().unwrap().len();
    let data = rows
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect();
    (rows.len(), cols, data)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn condensed_matrices_match_the_fixture_in_both_indexings() {
    let fx = fixture("seed");
    let c = &fx["condensing"];
    let (n, _, a) = mat(&c["A"]);
    let (_, m, b) = mat(&c["B"]);
    let (_, _, q) = mat(&c["Q"]);
    let (_, _, r) = mat(&c["R"]);
    let (_, _, p) = mat(&c["P"]);
    let cases = c["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    for case in cases {
        let nh = case["N"].as_u64().unwrap() as usize;
        let seed = case["indexing"].as_str().unwrap().starts_with("seed");
        let indexing = if seed {
            Indexing::Seed
        } else {
            Indexing::Terminal
        };
        let (mut sx, mut su) = (vec![0.0; nh * n * n], vec![0.0; nh * n * nh * m]);
        condense::prediction(&a, &b, n, m, nh, &mut sx, &mut su).unwrap();
        let (mut abar, mut bbar) = (vec![0.0; nh * n * n], vec![0.0; nh * n * nh * m]);
        condense::condensed_ab(&sx, &su, n, m, nh, indexing, &mut abar, &mut bbar).unwrap();
        let (mut h, mut f_x) = (vec![0.0; nh * m * nh * m], vec![0.0; nh * m * n]);
        let mut work = vec![0.0; condense::cost_work_len(n, m, nh)];
        let terminal = if seed { None } else { Some(&p[..]) };
        condense::cost(
            &sx, &su, &q, &r, None, terminal, n, m, nh, &mut h, &mut f_x, &mut work,
        )
        .unwrap();
        for (name, ours) in [("Abar", &abar), ("Bbar", &bbar), ("H", &h), ("Fx", &f_x)] {
            let (_, _, want) = mat(&case[name]);
            let d = max_diff(ours, &want);
            assert!(d <= 1e-12, "N={nh} seed={seed} {name}: max diff {d:e}");
        }
        if seed {
            // The seed's indexing leaves u(N−1) out of every state: last block row of F_x is 0.
            assert!(f_x[(nh - 1) * m * n..].iter().all(|v| *v == 0.0));
        }
    }
}

#[test]
fn zero_order_hold_matches_the_fixture() {
    let fx = fixture("bench");
    let mut checked = 0;
    for prob in fx.as_array().unwrap() {
        let Some(ts) = prob["ts"].as_f64() else {
            continue;
        };
        let (n, _, ac) = mat(&prob["Ac"]);
        let (_, m, bc) = mat(&prob["Bc"]);
        let (_, _, a_want) = mat(&prob["A"]);
        let (_, _, b_want) = mat(&prob["B"]);
        let (mut ad, mut bd) = (vec![0.0; n * n], vec![0.0; n * m]);
        let mut work = vec![0.0; zoh::zoh_work_len(n, m)];
        zoh::zoh(&ac, &bc, n, m, ts, &mut ad, &mut bd, &mut work).unwrap();
        let scale = a_want.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        let da = max_diff(&ad, &a_want);
        let db = max_diff(&bd, &b_want);
        assert!(
            da <= 1e-12 * scale && db <= 1e-12 * scale,
            "{}: {da:e} {db:e}",
            prob["name"]
        );
        checked += 1;
    }
    assert_eq!(checked, 2, "masses and AFTI-16 have continuous data");
}

/// The seed's example (2.130)–(2.136) compiled by the macro in its indexing (N = 3, no
/// terminal weight) and in the usual one (N = 5, terminal weight P): the emitted `pub const`
/// tables against the fixture.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 0.5), r = [[0.1]],
    horizon = 3, terminal = none,
)]
pub struct Seed3;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 0.5), r = [[0.1]],
    horizon = 5, p = [[2.0, 0.1], [0.1, 1.0]],
)]
pub struct Terminal5;

#[test]
fn emitted_tables_match_the_fixture() {
    let fx = fixture("seed");
    let cases = fx["condensing"]["cases"].as_array().unwrap();
    let find = |nh: u64, seed: bool| {
        cases
            .iter()
            .find(|c| {
                c["N"].as_u64() == Some(nh)
                    && c["indexing"].as_str().unwrap().starts_with("seed") == seed
            })
            .unwrap()
    };
    let tables: [(&Value, [&[f64]; 4]); 2] = [
        (
            find(3, true),
            [&Seed3::A_BAR, &Seed3::B_BAR, &Seed3::H, &Seed3::F_X],
        ),
        (
            find(5, false),
            [
                &Terminal5::A_BAR,
                &Terminal5::B_BAR,
                &Terminal5::H,
                &Terminal5::F_X,
            ],
        ),
    ];
    for (case, ours) in tables {
        for (name, t) in ["Abar", "Bbar", "H", "Fx"].iter().zip(ours) {
            let (_, _, want) = mat(&case[*name]);
            let d = max_diff(t, &want);
            assert!(d <= 1e-12, "{name} (N = {}): {d:e}", case["N"]);
        }
    }
    assert_eq!(Seed3::INDEXING, Indexing::Seed);
    // The seed's indexing leaves u(N−1) unused: no state depends on it.
    assert!(Seed3::F_X[4..6].iter().all(|v| *v == 0.0));
}
