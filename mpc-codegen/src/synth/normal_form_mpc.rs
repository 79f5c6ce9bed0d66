//! The QP data of an MPC on the exactly linear normal form (2.171): per output an r_i-integrator
//! chain y_i^(r_i) = v_i, discretised exactly under a held v, condensed by
//! `mpc_runtime::condense` into H, F_e, S_x, S_u, with H's inverse factor — all at compile time.
//! The rows of the input limits depend on the state and are built at run time
//! (`mpc_runtime::controller::normal_form`).

use crate::analyse::lie::Analysis;
use crate::parse::normal_form_mpc::{LaterStages, NfMpcDecl, Valued};
use mpc_runtime::condense;
use mpc_runtime::qp::dense::inverse_factor;

/// Everything fixed of the controller (row-major f64; nv = N·m).
#[derive(Clone, Debug)]
pub struct NfMpcData {
    /// Relative degrees r_i.
    pub r: Vec<usize>,
    /// Σ r_i.
    pub nz: usize,
    /// Number of inputs = outputs.
    pub m: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Sample time.
    pub ts: f64,
    /// Discrete chain matrices A (nz × nz), B (nz × m).
    pub a: Vec<f64>,
    /// See `a`.
    pub b: Vec<f64>,
    /// Weights (diagonals).
    pub q: Vec<f64>,
    /// See `q`.
    pub r_w: Vec<f64>,
    /// See `q`.
    pub p: Vec<f64>,
    /// H (nv × nv) and its inverse factor.
    pub h: Vec<f64>,
    /// See `h`.
    pub linv: Vec<f64>,
    /// F_e (nv × nz), H_v (nv × m), K_e (nv × nz).
    pub f_e: Vec<f64>,
    /// See `f_e`.
    pub h_v: Vec<f64>,
    /// See `f_e`.
    pub k_e: Vec<f64>,
    /// S_x (N·nz × nz), S_u (N·nz × nv).
    pub sx: Vec<f64>,
    /// See `sx`.
    pub su: Vec<f64>,
    /// Output rows (index into z(1..N), sign, signed bound).
    pub out_rows: Vec<(usize, f64, f64)>,
    /// Input limits (±1e30: none).
    pub u_min: Vec<f64>,
    /// See `u_min`.
    pub u_max: Vec<f64>,
    /// Initial output reference.
    pub y_ref: Vec<f64>,
    /// Default approximation of the later stages.
    pub later: LaterStages,
    /// Iteration limit.
    pub max_iterations: Option<u32>,
    /// cond(H) (2-norm, from the eigenvalue bounds of the Cholesky factor: an estimate).
    pub cond_h: f64,
    /// Soft output bounds (ρ, slack weight w): one slack ε_c ≥ 0 per bounded output channel,
    /// appended to V; the cost gains ρ·ε + ½w·ε² and every bound row of channel c is relaxed by ε_c.
    pub soft: Option<(f64, f64)>,
    /// Number of slacks (0 without `soft_penalty`).
    pub ns: usize,
    /// The slack of each output row (empty without `soft_penalty`).
    pub out_slack: Vec<usize>,
}

impl NfMpcData {
    /// nd = N·m + ns, the number of decision variables (V, then the slacks).
    pub fn nd(&self) -> usize {
        self.horizon * self.m + self.ns
    }
}

/// The exact discretisation of one chain of r integrators under a held input: A = e^{JT} with
/// `A[i][j] = T^(j−i)/(j−i)!`, `B[i] = T^(r−i)/(r−i)!`.
pub fn chain(r: usize, ts: f64) -> (Vec<f64>, Vec<f64>) {
    let fact = |k: usize| (1..=k).map(|v| v as f64).product::<f64>();
    let mut a = vec![0.0; r * r];
    let mut b = vec![0.0; r];
    for i in 0..r {
        for j in i..r {
            a[i * r + j] = ts.powi((j - i) as i32) / fact(j - i);
        }
        b[i] = ts.powi((r - i) as i32) / fact(r - i);
    }
    (a, b)
}

fn check_len(v: &Valued<Vec<f64>>, len: usize, what: &str) -> syn::Result<()> {
    if v.value.len() != len {
        return Err(syn::Error::new_spanned(
            &v.expr,
            format!(
                "{what} needs {len} entr{} here, got {}",
                if len == 1 { "y" } else { "ies" },
                v.value.len()
            ),
        ));
    }
    if v.value.iter().any(|x| !x.is_finite()) {
        return Err(syn::Error::new_spanned(
            &v.expr,
            format!("{what} must be finite numbers"),
        ));
    }
    Ok(())
}

fn positive(v: &Valued<Vec<f64>>, strict: bool, what: &str) -> syn::Result<()> {
    if v.value
        .iter()
        .any(|&x| if strict { x <= 0.0 } else { x < 0.0 })
    {
        return Err(syn::Error::new_spanned(
            &v.expr,
            format!(
                "{what} must be {} (a diagonal weight)",
                if strict { "positive" } else { "non-negative" }
            ),
        ));
    }
    Ok(())
}

fn limits(
    lo: &Option<Valued<Vec<f64>>>,
    hi: &Option<Valued<Vec<f64>>>,
    len: usize,
    what: &str,
) -> syn::Result<(Vec<f64>, Vec<f64>)> {
    let lo_v = match lo {
        Some(v) => {
            check_len(v, len, &format!("`{what}_min`"))?;
            v.value.clone()
        }
        None => vec![-1e30; len],
    };
    let hi_v = match hi {
        Some(v) => {
            check_len(v, len, &format!("`{what}_max`"))?;
            v.value.clone()
        }
        None => vec![1e30; len],
    };
    if let Some(i) = (0..len).find(|&i| lo_v[i] >= hi_v[i]) {
        let e = hi.as_ref().or(lo.as_ref()).map(|v| &v.expr);
        let msg = format!(
            "`{what}_min[{i}]` = {} is not below `{what}_max[{i}]` = {}: each lower limit must be smaller than its upper limit",
            lo_v[i], hi_v[i]
        );
        return Err(match e {
            Some(e) => syn::Error::new_spanned(e, msg),
            None => syn::Error::new(proc_macro2::Span::call_site(), msg),
        });
    }
    Ok((lo_v, hi_v))
}

/// Checks the keys against the analysed model and computes every fixed table.
pub fn synthesize(d: &NfMpcDecl, an: &Analysis, nu: usize) -> syn::Result<NfMpcData> {
    let r: Vec<usize> = an.relative_degree();
    let nz: usize = r.iter().sum();
    let m = r.len();
    if m != nu {
        return Err(syn::Error::new(
            d.span,
            format!(
                "`normal_form_mpc` needs as many outputs as inputs (a square decoupling matrix A(x)); the model has {m} outputs and {nu} inputs"
            ),
        ));
    }
    check_len(
        &d.q,
        nz,
        "`q` (one weight per entry of z = (y_1, ẏ_1, …, y_1^(r_1−1), y_2, …))",
    )?;
    positive(&d.q, false, "`q`")?;
    check_len(&d.r, m, "`r` (one weight per virtual input v_i)")?;
    positive(&d.r, true, "`r`")?;
    let p = match &d.p {
        Some(p) => {
            check_len(p, nz, "`p` (one terminal weight per entry of z)")?;
            positive(p, false, "`p`")?;
            p.value.clone()
        }
        None => d.q.value.clone(),
    };
    let (u_min, u_max) = limits(&d.u_min, &d.u_max, nu, "u")?;
    let (y_min, y_max) = limits(&d.y_min, &d.y_max, m, "y")?;
    let y_ref = match &d.y_ref {
        Some(v) => {
            check_len(v, m, "`y_ref` (one value per output)")?;
            v.value.clone()
        }
        None => vec![0.0; m],
    };
    if d.later.0 == LaterStages::Predicted && an.zero_dynamics > 0 {
        let msg = format!(
            "`later_stages = predicted` recovers x from z = Φ(x), which needs Σr = n; this model has Σr = {nz} < n = {}: use `later_stages = frozen`",
            nz + an.zero_dynamics
        );
        return Err(match &d.later.1 {
            Some(e) => syn::Error::new_spanned(e, msg),
            None => syn::Error::new(d.span, msg),
        });
    }
    // Soft output bounds: one slack per bounded output channel.
    let bounded: Vec<usize> = (0..m)
        .filter(|&i| y_max[i] < 1e30 || y_min[i] > -1e30)
        .collect();
    let soft = d.soft.as_ref().map(|s| s.value);
    if let (Some(s), true) = (&d.soft, bounded.is_empty()) {
        return Err(syn::Error::new_spanned(
            &s.expr,
            "`soft_penalty` makes the output bounds soft, but this declaration has none: give `y_min`/`y_max`, or drop `soft_penalty`",
        ));
    }
    let ns = if soft.is_some() { bounded.len() } else { 0 };
    let (a, b) = block_chains(&r, d.ts);
    let weights = Weights {
        q: &d.q.value,
        r: &d.r.value,
        p: &p,
        slack: soft.map(|s| (ns, s.1)),
    };
    let tables = condensed(&a, &b, nz, m, d.horizon, &weights)
        .ok_or_else(|| syn::Error::new(d.span, "the condensed QP could not be formed (overflow: shorten the horizon or the sample time)"))?;
    let (h, linv, f_e, h_v, k_e, sx, su, cond_h) = tables;
    // Output rows: y_i is z entry offset_i; for stage k (z(k+1)), index k·nz + offset_i.
    let mut out_rows = Vec::new();
    let mut out_slack = Vec::new();
    for k in 0..d.horizon {
        let mut off = 0;
        for (i, ri) in r.iter().enumerate() {
            let slack = bounded.iter().position(|&c| c == i).unwrap_or(0);
            if y_max[i] < 1e30 {
                out_rows.push((k * nz + off, 1.0, y_max[i]));
                out_slack.push(slack);
            }
            if y_min[i] > -1e30 {
                out_rows.push((k * nz + off, -1.0, -y_min[i]));
                out_slack.push(slack);
            }
            off += ri;
        }
    }
    if ns == 0 {
        out_slack.clear();
    }
    Ok(NfMpcData {
        r,
        nz,
        m,
        horizon: d.horizon,
        ts: d.ts,
        a,
        b,
        q: d.q.value.clone(),
        r_w: d.r.value.clone(),
        p,
        h,
        linv,
        f_e,
        h_v,
        k_e,
        sx,
        su,
        out_rows,
        u_min,
        u_max,
        y_ref,
        later: d.later.0,
        max_iterations: d.max_iterations,
        cond_h,
        soft,
        ns,
        out_slack,
    })
}

/// The block-diagonal A (nz × nz) and B (nz × m) of all chains.
pub fn block_chains(r: &[usize], ts: f64) -> (Vec<f64>, Vec<f64>) {
    let nz: usize = r.iter().sum();
    let m = r.len();
    let mut a = vec![0.0; nz * nz];
    let mut b = vec![0.0; nz * m];
    let mut off = 0;
    for (i, &ri) in r.iter().enumerate() {
        let (ac, bc) = chain(ri, ts);
        for p in 0..ri {
            for q in 0..ri {
                a[(off + p) * nz + off + q] = ac[p * ri + q];
            }
            b[(off + p) * m + i] = bc[p];
        }
        off += ri;
    }
    (a, b)
}

type Tables = (
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    f64,
);

/// The diagonal weights of the cost, and the slacks (count, weight) of soft output bounds.
struct Weights<'a> {
    q: &'a [f64],
    r: &'a [f64],
    p: &'a [f64],
    slack: Option<(usize, f64)>,
}

/// Appends `ns` slack variables with weight `w` to the nv × nv H and the nv-row F_e: H becomes
/// blockdiag(H, w·I), F_e gains zero rows (the slacks' linear term ρ is added at run time).
fn with_slacks(
    h: &[f64],
    f_e: &[f64],
    nv: usize,
    nz: usize,
    ns: usize,
    w: f64,
) -> (Vec<f64>, Vec<f64>) {
    let nd = nv + ns;
    let mut hd = vec![0.0; nd * nd];
    for i in 0..nv {
        hd[i * nd..i * nd + nv].copy_from_slice(&h[i * nv..(i + 1) * nv]);
    }
    for s in nv..nd {
        hd[s * nd + s] = w;
    }
    let mut fd = f_e.to_vec();
    fd.resize(nd * nz, 0.0);
    (hd, fd)
}

/// H, L⁻¹, F_e, H_v, K_e, S_x, S_u and a cond(H) estimate, by the runtime's condensing (with
/// slacks: the first four over nd = nv + ns decision variables).
fn condensed(
    a: &[f64],
    b: &[f64],
    nz: usize,
    m: usize,
    n_h: usize,
    wt: &Weights<'_>,
) -> Option<Tables> {
    let (q, r, p) = (wt.q, wt.r, wt.p);
    let nv = n_h * m;
    let diag = |d: &[f64]| {
        let k = d.len();
        let mut out = vec![0.0; k * k];
        for i in 0..k {
            out[i * k + i] = d[i];
        }
        out
    };
    let (qm, rm, pm) = (diag(q), diag(r), diag(p));
    let mut sx = vec![0.0; n_h * nz * nz];
    let mut su = vec![0.0; n_h * nz * nv];
    condense::prediction(a, b, nz, m, n_h, &mut sx, &mut su).ok()?;
    let mut h = vec![0.0; nv * nv];
    let mut f_e = vec![0.0; nv * nz];
    let mut work = vec![0.0; condense::cost_work_len(nz, m, n_h)];
    condense::cost(
        &sx,
        &su,
        &qm,
        &rm,
        None,
        Some(&pm),
        nz,
        m,
        n_h,
        &mut h,
        &mut f_e,
        &mut work,
    )
    .ok()?;
    let (h, f_e) = match wt.slack {
        Some((ns, w)) => with_slacks(&h, &f_e, nv, nz, ns, w),
        None => (h, f_e),
    };
    let (nvv, nv) = (nv, nv + wt.slack.map_or(0, |s| s.0));
    let mut linv = vec![0.0; nv * nv];
    inverse_factor(&h, nv, &mut linv).ok()?;
    // H_v = H (1 ⊗ I_m; 0) (the slacks' columns are not part of 1 ⊗ v_r).
    let mut h_v = vec![0.0; nv * m];
    for i in 0..nv {
        for c in 0..nvv {
            h_v[i * m + c % m] += h[i * nv + c];
        }
    }
    // K_e = −H⁻¹ F_e, by the runtime's routine (the one `#[linear_mpc]` uses).
    let mut k_e = vec![0.0; nv * nz];
    let mut scratch = vec![0.0; nv * nz];
    condense::unconstrained_map(&linv, &f_e, nv, nz, None, &mut k_e, &mut scratch).ok()?;
    // cond(H) ≈ (max L_ii / min L_ii)², a cheap estimate for the report.
    let d: Vec<f64> = (0..nv).map(|i| linv[i * nv + i]).collect();
    let (lo, hi) = d.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &v| {
        (lo.min(v), hi.max(v))
    });
    let cond_h = (hi / lo).powi(2);
    let all = [&h, &linv, &f_e, &h_v, &k_e, &sx, &su];
    if all.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
        return None;
    }
    Some((h, linv, f_e, h_v, k_e, sx, su, cond_h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_is_the_exact_zero_order_hold_of_the_integrators() {
        // Compare with the runtime's matrix exponential of [J B; 0 0].
        for r in 1..=4 {
            let ts = 0.1;
            let (a, b) = chain(r, ts);
            let mut jc = vec![0.0; r * r];
            for i in 0..r - 1 {
                jc[i * r + i + 1] = 1.0;
            }
            let mut bc = vec![0.0; r];
            bc[r - 1] = 1.0;
            let mut ad = vec![0.0; r * r];
            let mut bd = vec![0.0; r];
            let mut work = vec![0.0; mpc_runtime::zoh::zoh_work_len(r, 1)];
            mpc_runtime::zoh::zoh(&jc, &bc, r, 1, ts, &mut ad, &mut bd, &mut work).expect("zoh");
            for (x, y) in a.iter().zip(&ad).chain(b.iter().zip(&bd)) {
                assert!((x - y).abs() < 1e-13, "r = {r}: {x} vs {y}");
            }
        }
    }
}
