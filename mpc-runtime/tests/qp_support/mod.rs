//! Test and benchmark support: the benchmark MPC problems of `tests/fixtures/mpc_benchmarks.json`
//! and a small, independent condensing (2.128)–(2.136) in the fixture's convention (X = x(1..N),
//! terminal weight P, state bounds on x(1..N) as rows W U ≤ v, input bounds as simple bounds).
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

/// Condenses a benchmark at horizon `horizon` (the fixture's own N for the reference values).
pub fn condense(bm: &Benchmark, horizon: usize) -> Condensed {
    let (nx, nu, nn) = (bm.nx, bm.nu, horizon);
    let n = nu * nn;
    // Ā: rows x(1..N) = A^(k+1); B̄ block (k, j) = A^(k−j) B for j ≤ k (2.132 shifted by one).
    let mut abar = vec![0.0; nn * nx * nx];
    let mut pw = bm.a.clone();
    let mut apows = vec![]; // A^0 .. A^(N-1) B products
    let mut ab = bm.b.clone(); // A^i B
    for k in 0..nn {
        abar[k * nx * nx..(k + 1) * nx * nx].copy_from_slice(&pw);
        pw = matmul(&bm.a, &pw, nx, nx, nx);
        apows.push(ab.clone());
        ab = matmul(&bm.a, &ab, nx, nx, nu);
    }
    let mut bbar = vec![0.0; nn * nx * n];
    for k in 0..nn {
        for j in 0..=k {
            let blk = &apows[k - j];
            for r in 0..nx {
                for c in 0..nu {
                    bbar[(k * nx + r) * n + j * nu + c] = blk[r * nu + c];
                }
            }
        }
    }
    // Q̄ = diag(Q, …, Q, P); QB = Q̄ B̄ and QA = Q̄ Ā blockwise.
    let mut qb = vec![0.0; nn * nx * n];
    let mut qa = vec![0.0; nn * nx * nx];
    for k in 0..nn {
        let wq = if k == nn - 1 { &bm.p } else { &bm.q };
        let blk = matmul(wq, &bbar[k * nx * n..(k + 1) * nx * n], nx, nx, n);
        qb[k * nx * n..(k + 1) * nx * n].copy_from_slice(&blk);
        let blk = matmul(wq, &abar[k * nx * nx..(k + 1) * nx * nx], nx, nx, nx);
        qa[k * nx * nx..(k + 1) * nx * nx].copy_from_slice(&blk);
    }
    let mut bt = vec![0.0; n * nn * nx];
    for i in 0..nn * nx {
        for j in 0..n {
            bt[j * nn * nx + i] = bbar[i * n + j];
        }
    }
    let mut h = matmul(&bt, &qb, n, nn * nx, n);
    for k in 0..nn {
        for r in 0..nu {
            for c in 0..nu {
                h[(k * nu + r) * n + k * nu + c] += bm.r[r * nu + c];
            }
        }
    }
    h.iter_mut().for_each(|x| *x *= 2.0);
    // Symmetrize exactly (rounding in the products).
    for i in 0..n {
        for j in 0..i {
            let s = 0.5 * (h[i * n + j] + h[j * n + i]);
            h[i * n + j] = s;
            h[j * n + i] = s;
        }
    }
    let mut f_x = matmul(&bt, &qa, n, nn * nx, nx);
    f_x.iter_mut().for_each(|x| *x *= 2.0);
    let xr: Vec<f64> = (0..nn).flat_map(|_| bm.x_r.iter().copied()).collect();
    let f_r: Vec<f64> = matvec(
        &bt,
        &matvec_blocks(&qb_blocks_q(bm, nn), &xr, nn, nx),
        n,
        nn * nx,
    )
    .iter()
    .map(|x| -2.0 * x)
    .collect();
    // State bounds on x(1..N): B̄ row ≤ x_max − Ā row x0; −B̄ row ≤ −x_min + Ā row x0.
    let (mut w, mut v_c, mut v_x) = (vec![], vec![], vec![]);
    for k in 0..nn {
        for i in 0..nx {
            let row = k * nx + i;
            if bm.x_max[i] < 1e30 {
                w.extend_from_slice(&bbar[row * n..(row + 1) * n]);
                v_c.push(bm.x_max[i]);
                v_x.extend(abar[row * nx..(row + 1) * nx].iter().map(|x| -x));
            }
            if bm.x_min[i] > -1e30 {
                w.extend(bbar[row * n..(row + 1) * n].iter().map(|x| -x));
                v_c.push(-bm.x_min[i]);
                v_x.extend_from_slice(&abar[row * nx..(row + 1) * nx]);
            }
        }
    }
    let m_in = v_c.len();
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

/// Q̄ as blocks (Q, …, Q, P).
fn qb_blocks_q(bm: &Benchmark, nn: usize) -> Vec<Vec<f64>> {
    (0..nn)
        .map(|k| {
            if k == nn - 1 {
                bm.p.clone()
            } else {
                bm.q.clone()
            }
        })
        .collect()
}

/// Block-diagonal matrix times vector.
fn matvec_blocks(blocks: &[Vec<f64>], x: &[f64], nn: usize, nx: usize) -> Vec<f64> {
    (0..nn)
        .flat_map(|k| matvec(&blocks[k], &x[k * nx..(k + 1) * nx], nx, nx))
        .collect()
}
