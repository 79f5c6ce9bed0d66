//! Criterion benchmark: the `step` of the controllers `#[mpc::linear_mpc]` emits for the
//! benchmark problems (`examples/bench_models/`), each iteration running the fixture's 15
//! closed-loop states in order from a fresh controller (made outside the timed region), beside
//! a bare F_x·x0 product (nalgebra, static sizes) on the same states.
//!
//! `pruned_rows`: a double integrator with state bounds (N = 30, 120 rows, 26 pruned) compiled with and
//! without a declared box of states (`x0_min`, `x0_max`: the rows the input bounds imply for
//! every x(0) in the box left out, `controller::prune`), stepped on the same 30 states of a
//! closed loop that stays in the box and meets the bounds.
//!
//! Run: `cargo bench --bench step` (or `cargo bench --bench step -- afti16`).

#[path = "../mpc-runtime/tests/qp_support/mod.rs"]
mod qp_support;

#[path = "../examples/bench_models/mod.rs"]
mod bench_models;

use std::hint::black_box;

use bench_models::{
    Afti16, Afti16Mpc, DoubleIntegrator, DoubleIntegratorMpc, Masses, MassesMpc, Quadrotor,
    Quadrotor20, Quadrotor20Mpc, QuadrotorMpc,
};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use qp_support::benchmarks;

macro_rules! group {
    ($c:expr, $all:expr, $plant:ty, $ctrl:ty, $fixture:expr, $label:expr) => {{
        type P = $plant;
        const NX: usize = P::NX;
        const NZ: usize = P::N_VAR;
        let bm = $all
            .iter()
            .find(|b| b.name == $fixture)
            .expect("fixture problem");
        let states: Vec<[f64; NX]> = bm
            .closed_loop
            .iter()
            .map(|(x, _)| x.as_slice().try_into().unwrap())
            .collect();
        let f_x = nalgebra::SMatrix::<f64, NZ, NX>::from_row_slice(&P::F_X);
        let mut g = $c.benchmark_group($label);
        g.sample_size(20);
        g.bench_function("emitted_step_15", |b| {
            b.iter_batched(
                <$ctrl>::new,
                |mut c| {
                    for x in &states {
                        black_box(c.step(black_box(x)).expect("finite state"));
                    }
                },
                BatchSize::SmallInput,
            )
        });
        g.bench_function("bare_fx_x0_15", |b| {
            b.iter(|| {
                for x in &states {
                    let xv = nalgebra::SVector::<f64, NX>::from_column_slice(black_box(x));
                    black_box(f_x * xv);
                }
            })
        });
        g.finish();
    }};
}

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 30,
    u_min = [-1.0], u_max = [1.0], x_min = [-3.0, -0.6], x_max = [3.0, 0.6],
    x0_min = [-2.0, -0.3], x0_max = [2.0, 0.3],
)]
pub struct DiBoxed;

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 0.1), r = [[0.1]], horizon = 30,
    u_min = [-1.0], u_max = [1.0], x_min = [-3.0, -0.6], x_max = [3.0, 0.6],
)]
pub struct DiFull;

/// The closed loop of `DiFullMpc` from (−2, 0.3), reset to the box's corners every 10 steps.
fn pruned_states() -> Vec<[f64; 2]> {
    let mut c = DiFullMpc::<f64>::new();
    let mut out = Vec::new();
    for x0 in [[-2.0, 0.3], [2.0, -0.3], [-1.9, -0.3]] {
        let mut x: [f64; 2] = x0;
        for _ in 0..10 {
            out.push(x);
            let u = c.step(&x).expect("finite state").u[0];
            x = [x[0] + 0.1 * x[1] + 0.005 * u, x[1] + 0.1 * u];
        }
    }
    out
}

fn bench_pruned(c: &mut Criterion) {
    let states = pruned_states();
    let mut g = c.benchmark_group("pruned_rows");
    g.sample_size(30);
    g.bench_function("full_step_30", |b| {
        b.iter_batched(
            DiFullMpc::<f64>::new,
            |mut c| {
                for x in &states {
                    black_box(c.step(black_box(x)).expect("finite state"));
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.bench_function("pruned_step_30", |b| {
        b.iter_batched(
            DiBoxedMpc::<f64>::new,
            |mut c| {
                for x in &states {
                    black_box(c.step(black_box(x)).expect("finite state"));
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    bench_pruned(c);
    let all = benchmarks(include_str!("../tests/fixtures/mpc_benchmarks.json"));
    group!(
        c,
        all,
        Masses,
        MassesMpc<f64>,
        "oscillating_masses",
        "oscillating_masses_N30"
    );
    group!(
        c,
        all,
        Quadrotor,
        QuadrotorMpc<f64>,
        "quadrotor",
        "quadrotor_N10"
    );
    group!(
        c,
        all,
        Quadrotor20,
        Quadrotor20Mpc<f64>,
        "quadrotor",
        "quadrotor_N20"
    );
    group!(c, all, Afti16, Afti16Mpc<f64>, "afti16", "afti16_N10");
    group!(
        c,
        all,
        DoubleIntegrator,
        DoubleIntegratorMpc<f64>,
        "double_integrator",
        "double_integrator_N50"
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
