//! Side-by-side timing of the embedded dense QP step against Clarabel (issue 6), on 200-step
//! closed loops of the benchmark problems in `tests/fixtures/mpc_benchmarks.json`.
//!
//! Run: `cargo run --release --example bench_step`
//!
//! Per problem, one line:
//! `bench problem=… n=… m=… N=… ours_us=… clarabel_us=… clarabel_sparse_us=… speedup=… max_abs_diff=…`
//! with per-step medians in µs. The closed loop x(k+1) = A x + B u(0) + w(k) is driven by
//! Clarabel at gap and feasibility tolerances 1e-12 (the accuracy reference), with seeded
//! disturbances w (uniform ±0.5 on the oscillating masses' velocities, ±0.01 elsewhere); every
//! solver is then timed on the identical sequence of states. "ours" is the dense Goldfarb–Idnani
//! solver warm-started from the previous step, timed including z_unc = K x0 and W z_unc (the
//! products with precomputed matrices the emitted controller does); Clarabel is set up once and
//! only updated (q and b), at its default tolerances, solve time only (same for the sparse,
//! uncondensed formulation). F and v (shared by all) are formed outside the timed region.
//! A second line per problem compares our median on the steps where the unconstrained optimum
//! was feasible with a bare F_x·x0 product timed in the same run.

#[path = "../mpc-runtime/tests/qp_support/mod.rs"]
mod qp_support;

use std::hint::black_box;
use std::time::Instant;

use mpc::qp::clarabel::ClarabelQp;
use mpc::qp::dense::{self, DenseQp, DenseSolver};
use mpc::qp::{QpDims, QpSettings, QpSolver, QpStatus, QpStep};
use qp_support::{Benchmark, benchmarks, condense, matvec, sparse};

const STEPS: usize = 200;
const OURS_REPS: usize = 5;

struct Rng(u64);
impl Rng {
    fn uni(&mut self, a: f64, b: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        a + (b - a) * ((r >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn run(bm: &Benchmark, horizon: usize) {
    let c = condense(bm, horizon);
    let (n, m, nx, nu) = (c.n, c.m_in, bm.nx, bm.nu);
    let dims = QpDims {
        n,
        m_eq: 0,
        m_in: m,
        bounds: true,
    };

    // Compile-time data of the embedded solver: L⁻¹, K = −H⁻¹F_x, k_r = −H⁻¹f_r, W K, W k_r.
    let mut linv = vec![0.0; n * n];
    dense::inverse_factor(&c.h, n, &mut linv).expect("H positive definite");
    let qp = DenseQp::new(dims, &linv, &[], &c.w).expect("valid setup");
    let mut k = vec![0.0; n * nx];
    let mut col = vec![0.0; n];
    let mut tmp = vec![0.0; n];
    for j in 0..nx {
        for (i, ci) in col.iter_mut().enumerate() {
            *ci = c.f_x[i * nx + j];
        }
        qp.unconstrained(&col, &mut tmp).unwrap();
        for i in 0..n {
            k[i * nx + j] = tmp[i];
        }
    }
    let mut k_r = vec![0.0; n];
    qp.unconstrained(&c.f_r, &mut k_r).unwrap();
    let wk = qp_support::matmul(&c.w, &k, m, n, nx);
    let wk_r = matvec(&c.w, &k_r, m, n);

    // The closed loop, driven by tight Clarabel.
    let mut rng = Rng(0x5EED_0000 + horizon as u64);
    let mut x = bm.first_step.0.clone();
    let (f0, v0) = c.rhs(&x);
    let step0 = QpStep::new(&f0).ineq(&v0).bounds(&c.lb, &c.ub);
    let mut tight =
        ClarabelQp::new(dims, &c.h, &[], &c.w, &step0, QpSettings::clarabel_tight()).unwrap();
    let mut traj = Vec::with_capacity(STEPS);
    let mut infeasible = 0;
    let mut z = vec![0.0; n];
    for _ in 0..STEPS {
        let (f, v) = c.rhs(&x);
        let info = tight
            .solve(&QpStep::new(&f).ineq(&v).bounds(&c.lb, &c.ub), &mut z)
            .unwrap();
        let solved = info.status == QpStatus::Solved;
        if !solved {
            infeasible += 1;
        }
        traj.push((x.clone(), f, v, z.clone(), solved));
        let u: Vec<f64> = if solved {
            z[..nu].to_vec()
        } else {
            vec![0.0; nu]
        };
        let mut xn = matvec(&bm.a, &x, nx, nx);
        for (xi, bi) in xn.iter_mut().zip(matvec(&bm.b, &u, nx, nu)) {
            *xi += bi;
        }
        for (i, xi) in xn.iter_mut().enumerate() {
            let amp = if bm.name == "oscillating_masses" {
                if i >= nx / 2 { 0.5 } else { 0.0 }
            } else {
                0.01
            };
            if amp > 0.0 {
                *xi += rng.uni(-amp, amp);
            }
        }
        x = xn;
    }

    // Ours, warm-started along the sequence, OURS_REPS times from a cold workspace.
    let mut work = vec![0.0; dense::work_len(dims)];
    let mut iwork = vec![0; dense::iwork_len(dims)];
    let (mut t_ours, mut t_unc) = (Vec::new(), Vec::new());
    let mut max_diff: f64 = 0.0;
    let mut not_solved = 0;
    let mut iters = 0;
    let (mut z_unc, mut wz) = (vec![0.0; n], vec![0.0; m]);
    for rep in 0..OURS_REPS {
        let mut s = DenseSolver::new(qp, &mut work, &mut iwork, QpSettings::dense()).unwrap();
        s.reset();
        for (x, f, v, u_ref, ok) in &traj {
            let step = QpStep::new(f).ineq(v).bounds(&c.lb, &c.ub);
            let t0 = Instant::now();
            for i in 0..n {
                z_unc[i] = k_r[i] + dense_dot(&k[i * nx..(i + 1) * nx], x);
            }
            for i in 0..m {
                wz[i] = wk_r[i] + dense_dot(&wk[i * nx..(i + 1) * nx], x);
            }
            let info = s
                .solve_from_unconstrained_rows(black_box(&step), &z_unc, &wz, &mut z)
                .unwrap();
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            black_box(&z);
            t_ours.push(dt);
            if info.active == 0 && info.iterations == 0 {
                t_unc.push(dt);
            }
            if rep == 0 {
                iters += info.iterations as usize;
            }
            if rep == 0 && *ok {
                if info.status == QpStatus::Solved {
                    max_diff = max_diff.max(
                        z.iter()
                            .zip(u_ref)
                            .map(|(a, b)| (a - b).abs())
                            .fold(0.0, f64::max),
                    );
                } else {
                    not_solved += 1;
                }
            }
        }
    }

    // Clarabel at defaults on the same condensed QP, set up once, updated per step.
    let mut cl = ClarabelQp::new(dims, &c.h, &[], &c.w, &step0, QpSettings::clarabel()).unwrap();
    let mut t_cl = Vec::new();
    for (_, f, v, _, _) in &traj {
        let step = QpStep::new(f).ineq(v).bounds(&c.lb, &c.ub);
        let t0 = Instant::now();
        cl.solve(&step, &mut z).unwrap();
        t_cl.push(t0.elapsed().as_secs_f64() * 1e6);
    }

    // Clarabel at defaults on the sparse formulation.
    let sp = sparse(bm, horizon);
    let sdims = QpDims {
        n: sp.n,
        m_eq: sp.m_eq,
        m_in: 0,
        bounds: true,
    };
    let q0 = sp.q(&traj[0].0);
    let sstep0 = QpStep::new(&sp.f).eq(&q0).bounds(&sp.lb, &sp.ub);
    let mut cs =
        ClarabelQp::new(sdims, &sp.h, &sp.g, &[], &sstep0, QpSettings::clarabel()).unwrap();
    let mut zs = vec![0.0; sp.n];
    let mut t_cs = Vec::new();
    for (x, _, _, _, _) in &traj {
        let q = sp.q(x);
        let step = QpStep::new(&sp.f).eq(&q).bounds(&sp.lb, &sp.ub);
        let t0 = Instant::now();
        cs.solve(&step, &mut zs).unwrap();
        t_cs.push(t0.elapsed().as_secs_f64() * 1e6);
    }

    // A bare F_x·x0 product, batched to be measurable.
    let mut fbuf = vec![0.0; n];
    let mut t_mv = Vec::new();
    for (x, _, _, _, _) in traj.iter().take(50) {
        let t0 = Instant::now();
        for _ in 0..100 {
            for (i, fi) in fbuf.iter_mut().enumerate() {
                *fi = dense_dot(&c.f_x[i * nx..(i + 1) * nx], black_box(x));
            }
            black_box(&fbuf);
        }
        t_mv.push(t0.elapsed().as_secs_f64() * 1e6 / 100.0);
    }

    let unc_steps = t_unc.len() / OURS_REPS;
    let (ours, cla, spa, mv, unc) = (
        median(&mut t_ours),
        median(&mut t_cl),
        median(&mut t_cs),
        median(&mut t_mv),
        median(&mut t_unc),
    );
    println!(
        "bench problem={} n={n} m={m} N={horizon} ours_us={ours:.2} clarabel_us={cla:.1} clarabel_sparse_us={spa:.1} speedup={:.1} max_abs_diff={max_diff:.2e}",
        bm.name,
        cla / ours
    );
    println!(
        "      unconstrained_steps={unc_steps}/{STEPS} ours_unc_us={unc:.3} fx_x0_us={mv:.3} ratio={:.1} reference_not_solved_steps={infeasible} ours_not_solved={not_solved} ours_mean_iterations={:.2}",
        unc / mv,
        iters as f64 / STEPS as f64
    );
}

/// Plain dot product (what emitted code would write for a matrix–vector row).
fn dense_dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn main() {
    let all = benchmarks(include_str!("../tests/fixtures/mpc_benchmarks.json"));
    let by = |name: &str| {
        all.iter()
            .find(|b| b.name == name)
            .expect("fixture problem")
    };
    run(by("oscillating_masses"), 30);
    run(by("quadrotor"), 10);
    run(by("quadrotor"), 20);
    run(by("afti16"), 10);
    run(by("double_integrator"), 50);
}
