//! Criterion benchmark of the compile-time path (issue 6): `mpc_codegen::expand::linear_mpc` on
//! the oscillating-masses declaration (12 states, 3 inputs, input and state bounds, continuous
//! model discretised by the macro) at horizons N = 10, 30, 100 — parsing, ZOH, condensing,
//! synthesis of every table and emission of the tokens, i.e. the macro's whole work in a build.
//!
//! The nonlinear MPC of the pendulum at N = 20, 40, 80 (issue 14): its expansion does not grow
//! with N (the horizon only sizes arrays; condensing runs on line).
//!
//! Run: `cargo bench --bench expand` (full builds: `scripts/build_time.sh`).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use proc_macro2::TokenStream;

/// The attribute arguments of the oscillating masses (Wang & Boyd) at horizon `n`.
pub fn masses_attr(n: usize) -> String {
    let mut a = vec![vec![0.0; 12]; 12];
    for i in 0..6 {
        a[i][i + 6] = 1.0;
        a[i + 6][i] = -2.0;
        if i > 0 {
            a[i + 6][i - 1] = 1.0;
        }
        if i < 5 {
            a[i + 6][i + 1] = 1.0;
        }
    }
    let mut b = vec![vec![0.0; 3]; 12];
    b[6][0] = 1.0;
    b[7][0] = -1.0;
    b[8][1] = 1.0;
    b[9][2] = 1.0;
    b[10][1] = -1.0;
    b[11][2] = -1.0;
    let mat = |m: &Vec<Vec<f64>>| {
        let rows: Vec<String> = m
            .iter()
            .map(|r| {
                let v: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
                format!("[{}]", v.join(", "))
            })
            .collect();
        format!("[{}]", rows.join(", "))
    };
    let ones = |k: usize, v: f64| vec![format!("{v:?}"); k].join(", ");
    format!(
        "a_c = {}, b_c = {}, sample_time = 0.5, q = diag({}), r = diag({}), p = diag({}), \
         horizon = {n}, u_min = [{}], u_max = [{}], x_min = [{}], x_max = [{}]",
        mat(&a),
        mat(&b),
        ones(12, 1.0),
        ones(3, 1.0),
        ones(12, 1.0),
        ones(3, -0.5),
        ones(3, 0.5),
        ones(12, -4.0),
        ones(12, 4.0),
    )
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("expand_linear_mpc_masses");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    let item: TokenStream = "pub struct Masses;".parse().unwrap();
    for n in [10usize, 30, 100] {
        let attr: TokenStream = masses_attr(n).parse().unwrap();
        let out = mpc_codegen::expand::linear_mpc(attr.clone(), item.clone()).to_string();
        assert!(
            !out.contains("compile_error"),
            "the declaration expands without errors"
        );
        println!("N = {n}: expansion is {} bytes of tokens", out.len());
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |bch, _| {
            bch.iter(|| {
                mpc_codegen::expand::linear_mpc(black_box(attr.clone()), black_box(item.clone()))
            })
        });
    }
    g.finish();
}

/// The nonlinear MPC of the pendulum (2.150), as `bench_nmpc` declares it, at horizon `n`:
/// `control_affine` with the stacked `nonlinear_mpc` (Lie derivatives, F = f + gu and its exact
/// Jacobians as straight-line code, the terminal Riccati weight, the controller type).
fn nmpc_item(n: usize) -> TokenStream {
    format!(
        "#[mpc::nonlinear_mpc(sample_time = 0.05, horizon = {n}, substeps = 2, q = [10.0, 1.0], \
         r = [0.05], terminal = riccati, u_min = [-5.0], u_max = [5.0])] pub struct P;"
    )
    .parse()
    .unwrap()
}

fn bench_nmpc(c: &mut Criterion) {
    let mut g = c.benchmark_group("expand_nonlinear_mpc_pendulum");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(5));
    let attr: TokenStream = "state = [x1, x2], input = [u], f = [x2, -9.81 * x1.sin()], \
                             g = [0.0, 1.0], output = [x1], operating_point = [3.141592653589793, 0.0]"
        .parse()
        .unwrap();
    for n in [20usize, 40, 80] {
        let item = nmpc_item(n);
        let out = mpc_codegen::expand::control_affine(attr.clone(), item.clone()).to_string();
        assert!(
            !out.contains("compile_error"),
            "{}",
            &out[..out.len().min(400)]
        );
        assert!(out.contains("PNmpc"), "the stacked controller is emitted");
        println!(
            "nonlinear N = {n}: expansion is {} bytes of tokens",
            out.len()
        );
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |bch, _| {
            bch.iter(|| {
                mpc_codegen::expand::control_affine(
                    black_box(attr.clone()),
                    black_box(item.clone()),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench, bench_nmpc);
criterion_main!(benches);
