//! Test and benchmark support: the benchmark MPC problems of `tests/fixtures/mpc_benchmarks.json`,
//! their condensed QPs (2.128)–(2.136) through the runtime's one condensing implementation
//! (`mpc_runtime::condense`, in the fixture's convention: X = x(1..N), terminal weight P, state
//! bounds on x(1..N) as rows W U ≤ v, input bounds as simple bounds), and the sparse
//! (uncondensed) formulation a Clarabel user would write, for the baselines.
#![allow(dead_code)]

use serde_json::Value;

/// One benchmark problem from the fixture.
pub struct Benchmark {
    pub name: String,
    pub nx: usize,
    pub nu: usize,
    pub horizon: usize,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub q: Vec<f64>,
    pub r: Vec<f64>,
    pub p: Vec<f64>,
    pub u_min: Vec<f64>,
    pub u_max: Vec<f64>,
    pub x_min: Vec<f64>,
    pub x_max: Vec<f64>,
    pub x_r: Vec<f64>,
    /// (x0, U) of the fixture's first-step optimum.
    pub first_step: (Vec<f64>, Vec<f64>),
    /// The fixture's 15-step closed loop: (x, u) per step.
    pub closed_loop: Vec<(Vec<f64>, Vec<f64>)>,
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat_of(v: &Value) -> (Vec<f64>, usize, usize) {
    let rows = v.as_array().unwrap();
    let cols = rows[0].as_array().unwrap().len();
    (rows.iter().flat_map(vec_of).collect(), rows.len(), cols)
}

/// All benchmark problems, parsed from the JSON text of `mpc_benchmarks.json`.
pub fn benchmarks(json: &str) -> Vec<Benchmark> {
    let all: Value = serde_json::from_str(json).unwrap();
    all.as_array()
        .unwrap()
        .iter()
        .map(|v| {
            let (a, nx, _) = mat_of(&v["A"]);
            let (b, _, nu) = mat_of(&v["B"]);
            let fs = &v["reference_first_step"][0];
            Benchmark {
                name: v["name"].as_str().unwrap().to_string(),
                nx,
                nu,
                horizon: v["N"].as_u64().unwrap() as usize,
                a,
                b,
                q: mat_of(&v["Q"]).0,
                r: mat_of(&v["R"]).0,
                p: mat_of(&v["P"]).0,
                u_min: vec_of(&v["u_min"]),
                u_max: vec_of(&v["u_max"]),
                x_min: vec_of(&v["x_min"]),
                x_max: vec_of(&v["x_max"]),
                x_r: vec_of(&v["x_r"]),
                first_step: (vec_of(&fs["x0"]), vec_of(&fs["U"])),
                closed_loop: v["closed_loop_15"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|s| (vec_of(&s["x"]), vec_of(&s["u"])))
                    .collect(),
            }
        })
        .collect()
}

/// C = A·B for row-major A (r×k) and B (k×c).
pub fn matmul(a: &[f64], b: &[f64], r: usize, k: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for l in 0..k {
            let x = a[i * k + l];
            if x != 0.0 {
                for j in 0..c {
                    out[i * c + j] += x * b[l * c + j];
                }
            }
        }
    }
    out
}

/// y = M x for row-major M (r×c).
pub fn matvec(m: &[f64], x: &[f64], r: usize, c: usize) -> Vec<f64> {
    (0..r)
        .map(|i| (0..c).map(|j| m[i * c + j] * x[j]).sum())
        .collect()
}

/// The condensed QP of a benchmark as functions of x0:
/// H = 2(B̄ᵀQ̄B̄ + R̄) (2.135), F = F_x x0 + f_r (2.136 with the reference term),
/// W U ≤ v_c + V_x x0 (finite state bounds only), lb/ub the input bounds repeated N times.
pub struct Condensed {
    pub n: usize,
    pub m_in: usize,
    pub nx: usize,
    pub h: Vec<f64>,
    pub f_x: Vec<f64>,
    pub f_r: Vec<f64>,
    pub w: Vec<f64>,
    pub v_c: Vec<f64>,
    pub v_x: Vec<f64>,
    pub lb: Vec<f64>,
    pub ub: Vec<f64>,
}

impl Condensed {
    /// F and v at state x0.
    pub fn rhs(&self, x0: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut f = matvec(&self.f_x, x0, self.n, self.nx);
        for (fi, ri) in f.iter_mut().zip(&self.f_r) {
            *fi += ri;
        }
        let mut v = matvec(&self.v_x, x0, self.m_in, self.nx);
        for (vi, ci) in v.iter_mut().zip(&self.v_c) {
            *vi += ci;
        }
        (f, v)
    }
}

/// Condenses a benchmark at horizon `horizon` (the fixture's own N for the reference values)
/// with the runtime's condensing (`mpc_runtime::condense`, terminal indexing X = x(1..N)):
/// [`prediction`](mpc_runtime::condense::prediction), [`cost`](mpc_runtime::condense::cost)
/// and [`bound_rows`](mpc_runtime::condense::bound_rows) for the state bounds on x(1..N).
pub fn condense(bm: &Benchmark, horizon: usize) -> Condensed {
    use mpc_runtime::condense as cd;
    let (nx, nu, nn) = (bm.nx, bm.nu, horizon);
    let n = nu * nn;
    let (mut sx, mut su) = (vec![0.0; nn * nx * nx], vec![0.0; nn * nx * n]);
    cd::prediction(&bm.a, &bm.b, nx, nu, nn, &mut sx, &mut su).unwrap();
    let (mut h, mut f_x) = (vec![0.0; n * n], vec![0.0; n * nx]);
    let mut work = vec![0.0; cd::cost_work_len(nx, nu, nn)];
    cd::cost(
        &sx,
        &su,
        &bm.q,
        &bm.r,
        None,
        Some(&bm.p),
        nx,
        nu,
        nn,
        &mut h,
        &mut f_x,
        &mut work,
    )
    .unwrap();
    // Symmetrize exactly (rounding in the products).
    for i in 0..n {
        for j in 0..i {
            let s = 0.5 * (h[i * n + j] + h[j * n + i]);
            h[i * n + j] = s;
            h[j * n + i] = s;
        }
    }
    // The reference term of (x − x_r)ᵀQ(x − x_r): f_r = −2 Σ_k S_u,kᵀ Q_k x_r (Q_N = P).
    let mut f_r = vec![0.0; n];
    for k in 0..nn {
        let wq = if k == nn - 1 { &bm.p } else { &bm.q };
        let qxr = matvec(wq, &bm.x_r, nx, nx);
        for (c, fc) in f_r.iter_mut().enumerate() {
            for (l, ql) in qxr.iter().enumerate() {
                *fc -= 2.0 * su[(k * nx + l) * n + c] * ql;
            }
        }
    }
    let mut eye = vec![0.0; nx * nx];
    for i in 0..nx {
        eye[i * nx + i] = 1.0;
    }
    let m_in = cd::count_bound_rows(&bm.x_min, &bm.x_max, nn);
    let (mut w, mut v_c, mut v_x) = (vec![0.0; m_in * n], vec![0.0; m_in], vec![0.0; m_in * nx]);
    let rows = cd::bound_rows(
        &sx, &su, &eye, None, &bm.x_min, &bm.x_max, nx, nx, nu, nn, 1, nn, &mut w, &mut v_c,
        &mut v_x,
    )
    .unwrap();
    assert_eq!(rows, m_in);
    let lb = (0..nn).flat_map(|_| bm.u_min.iter().copied()).collect();
    let ub = (0..nn).flat_map(|_| bm.u_max.iter().copied()).collect();
    Condensed {
        n,
        m_in,
        nx,
        h,
        f_x,
        f_r,
        w,
        v_c,
        v_x,
        lb,
        ub,
    }
}

/// The same MPC problem posed sparsely (uncondensed), as a Clarabel user would: variables
/// z = (u(0..N−1), x(1..N)), equalities x(k+1) − A x(k) − B u(k) = 0 (with A x0 on the right for
/// k = 0), and the input and state bounds as simple bounds.
pub struct Sparse {
    pub n: usize,
    pub m_eq: usize,
    pub nx: usize,
    pub nu: usize,
    pub horizon: usize,
    pub h: Vec<f64>,
    pub f: Vec<f64>,
    pub g: Vec<f64>,
    pub a: Vec<f64>,
    pub lb: Vec<f64>,
    pub ub: Vec<f64>,
}

impl Sparse {
    /// Right-hand side of the equalities at x0: (A x0, 0, …, 0).
    pub fn q(&self, x0: &[f64]) -> Vec<f64> {
        let mut q = vec![0.0; self.m_eq];
        q[..self.nx].copy_from_slice(&matvec(&self.a, x0, self.nx, self.nx));
        q
    }
}

/// Builds the sparse formulation of a benchmark at horizon `horizon`.
pub fn sparse(bm: &Benchmark, horizon: usize) -> Sparse {
    let (nx, nu, nn) = (bm.nx, bm.nu, horizon);
    let n = nn * (nu + nx);
    let xo = nn * nu; // offset of x(1)
    let mut h = vec![0.0; n * n];
    let mut f = vec![0.0; n];
    for k in 0..nn {
        for r in 0..nu {
            for c in 0..nu {
                h[(k * nu + r) * n + k * nu + c] = 2.0 * bm.r[r * nu + c];
            }
        }
        let wq = if k == nn - 1 { &bm.p } else { &bm.q };
        for r in 0..nx {
            for c in 0..nx {
                h[(xo + k * nx + r) * n + xo + k * nx + c] = 2.0 * wq[r * nx + c];
            }
            f[xo + k * nx + r] = -2.0 * (0..nx).map(|c| wq[r * nx + c] * bm.x_r[c]).sum::<f64>();
        }
    }
    let m_eq = nn * nx;
    let mut g = vec![0.0; m_eq * n];
    for k in 0..nn {
        for r in 0..nx {
            let row = (k * nx + r) * n;
            g[row + xo + k * nx + r] = 1.0;
            if k > 0 {
                for c in 0..nx {
                    g[row + xo + (k - 1) * nx + c] = -bm.a[r * nx + c];
                }
            }
            for c in 0..nu {
                g[row + k * nu + c] = -bm.b[r * nu + c];
            }
        }
    }
    let mut lb: Vec<f64> = (0..nn).flat_map(|_| bm.u_min.iter().copied()).collect();
    let mut ub: Vec<f64> = (0..nn).flat_map(|_| bm.u_max.iter().copied()).collect();
    lb.extend((0..nn).flat_map(|_| bm.x_min.iter().copied()));
    ub.extend((0..nn).flat_map(|_| bm.x_max.iter().copied()));
    Sparse {
        n,
        m_eq,
        nx,
        nu,
        horizon,
        h,
        f,
        g,
        a: bm.a.clone(),
        lb,
        ub,
    }
}
