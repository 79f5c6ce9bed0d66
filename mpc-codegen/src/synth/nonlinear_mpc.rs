//! The data of a nonlinear MPC (`#[nonlinear_mpc]`): the symbolic right-hand side
//! F(x, u) = f(x) + g(x)u with its exact Jacobians ∂F/∂x, ∂F/∂u (emitted as straight-line code
//! with shared subterms once), the weights, bounds and references checked against the model,
//! and, for `terminal = riccati`, P from the discrete Riccati equation of Φ linearised at the
//! operating point — Φ and its sensitivities computed by the same RK4 code the controller runs
//! (`mpc_runtime::controller::nonlinear::phi`), on the symbolic model evaluated in f64.

use crate::analyse::lie::Analysis;
use crate::expr::{ExprId, Graph};
use crate::parse::model::ModelDecl;
use crate::parse::nonlinear_mpc::{NmpcDecl, Terminal};
use crate::parse::normal_form_mpc::Valued;
use mpc_runtime::controller::nonlinear::{NmpcModel, phi, phi_work_len};
use mpc_runtime::qp::NO_BOUND;

/// Everything the emitter needs (row-major f64).
#[derive(Clone, Debug)]
pub struct NmpcData {
    /// Sample time T_s.
    pub ts: f64,
    /// Horizon N.
    pub horizon: usize,
    /// RK4 substeps M.
    pub substeps: usize,
    /// n, m.
    pub nx: usize,
    /// See `nx`.
    pub nu: usize,
    /// diag Q, diag R.
    pub q: Vec<f64>,
    /// See `q`.
    pub r: Vec<f64>,
    /// P (n × n).
    pub p: Vec<f64>,
    /// How P was obtained (for the docs).
    pub p_source: &'static str,
    /// References.
    pub x_ref: Vec<f64>,
    /// See `x_ref`.
    pub u_ref: Vec<f64>,
    /// Input limits (±1e30: none).
    pub u_min: Vec<f64>,
    /// See `u_min`.
    pub u_max: Vec<f64>,
    /// State-bound rows of one stage: (state index, sign, signed bound).
    pub xb: Vec<(usize, f64, f64)>,
    /// Input-rate limits on u_k − u_{k−1} (±1e30: none).
    pub du_min: Vec<f64>,
    /// See `du_min`.
    pub du_max: Vec<f64>,
    /// Soft state bounds: (penalty ρ, slack weight w).
    pub soft: Option<(f64, f64)>,
    /// Converge-mode settings and the QP's iteration limit.
    pub sqp_iterations: Option<u32>,
    /// See `sqp_iterations`.
    pub tolerance: Option<f64>,
    /// See `sqp_iterations`.
    pub max_iterations: Option<u32>,
    /// F(x, u) (n), ∂F/∂x (n × n), ∂F/∂u (n × m): roots in the model's graph.
    pub rhs: Vec<ExprId>,
    /// See `rhs`.
    pub jx: Vec<ExprId>,
    /// See `rhs`.
    pub ju: Vec<ExprId>,
}

fn sized(v: &Valued<Vec<f64>>, len: usize, what: &str) -> syn::Result<Vec<f64>> {
    if v.value.len() != len {
        return Err(syn::Error::new_spanned(
            &v.expr,
            format!("{what}: expected {len} entries, got {}", v.value.len()),
        ));
    }
    Ok(v.value.clone())
}

fn weights(v: &Valued<Vec<f64>>, len: usize, what: &str, positive: bool) -> syn::Result<Vec<f64>> {
    let w = sized(v, len, what)?;
    let bad = w
        .iter()
        .find(|x| !(x.is_finite() && if positive { **x > 0.0 } else { **x >= 0.0 }));
    if let Some(x) = bad {
        let need = if positive { "positive" } else { "non-negative" };
        return Err(syn::Error::new_spanned(
            &v.expr,
            format!(
                "{what} must be finite and {need} (the Gauss–Newton Hessian is then positive definite), got {x}"
            ),
        ));
    }
    Ok(w)
}

fn bounds(
    lo: &Option<Valued<Vec<f64>>>,
    hi: &Option<Valued<Vec<f64>>>,
    len: usize,
    what: &str,
) -> syn::Result<(Vec<f64>, Vec<f64>)> {
    let lo_v = match lo {
        Some(v) => sized(v, len, &format!("the lower {what}"))?,
        None => vec![-NO_BOUND; len],
    };
    let hi_v = match hi {
        Some(v) => sized(v, len, &format!("the upper {what}"))?,
        None => vec![NO_BOUND; len],
    };
    for i in 0..len {
        if lo_v[i].is_nan() || hi_v[i].is_nan() || lo_v[i] > hi_v[i] {
            let at = hi.as_ref().or(lo.as_ref()).map(|v| v.expr.clone());
            let msg = format!(
                "the {what} of entry {i} are empty: lower {} > upper {}",
                lo_v[i], hi_v[i]
            );
            return Err(match at {
                Some(e) => syn::Error::new_spanned(e, msg),
                None => syn::Error::new(proc_macro2::Span::call_site(), msg),
            });
        }
    }
    Ok((lo_v, hi_v))
}

/// The input-rate limits: sized, ordered, and du_min ≤ 0 ≤ du_max (holding the input must be
/// allowed: the shifted guess repeats its last input).
fn rates(nm: &NmpcDecl, nu: usize) -> syn::Result<(Vec<f64>, Vec<f64>)> {
    let (lo, hi) = bounds(&nm.du_min, &nm.du_max, nu, "input-rate limits")?;
    for (v, vals, sign) in [(&nm.du_min, &lo, -1.0), (&nm.du_max, &hi, 1.0)] {
        let Some(v) = v else { continue };
        if let Some((j, x)) = vals.iter().enumerate().find(|(_, x)| sign * **x < 0.0) {
            let (which, need) = if sign < 0.0 {
                ("du_min", "≤ 0")
            } else {
                ("du_max", "≥ 0")
            };
            return Err(syn::Error::new_spanned(
                &v.expr,
                format!(
                    "`{which}` of input {j} must be {need} (holding the input must stay allowed), got {x}"
                ),
            ));
        }
    }
    Ok((lo, hi))
}

/// F, ∂F/∂x, ∂F/∂u in the model's graph (input variables named as the declared inputs).
fn symbolic(an: &mut Analysis) -> (Vec<ExprId>, Vec<ExprId>, Vec<ExprId>) {
    let model = &mut an.model;
    let (nx, nu) = (model.states.len(), model.inputs.len());
    let gr: &mut Graph = &mut model.graph;
    let us: Vec<ExprId> = model.inputs.iter().map(|u| gr.var(u)).collect();
    let mut rhs = Vec::with_capacity(nx);
    for i in 0..nx {
        let mut acc = model.f[i];
        for (j, &u) in us.iter().enumerate() {
            let t = gr.mul(model.g[j][i], u);
            acc = gr.add(acc, t);
        }
        rhs.push(gr.simplify(acc));
    }
    let jx: Vec<ExprId> = gr
        .jacobian(&rhs, &model.states)
        .into_iter()
        .flatten()
        .collect();
    let ju = (0..nx)
        .flat_map(|i| (0..nu).map(move |j| (i, j)))
        .map(|(i, j)| model.g[j][i])
        .collect();
    (rhs, jx, ju)
}

/// The symbolic model evaluated in f64 at given parameter values (for the compile-time DARE).
struct Evaluated<'a> {
    graph: &'a Graph,
    states: &'a [String],
    inputs: &'a [String],
    params: &'a [(String, f64)],
    roots: Vec<ExprId>,
    nx: usize,
    nu: usize,
    failed: core::cell::Cell<bool>,
}

impl Evaluated<'_> {
    fn eval(&self, x: &[f64], u: &[f64], n: usize, out: &mut [f64]) {
        let env = |name: &str| {
            if let Some(i) = self.states.iter().position(|s| s == name) {
                return Some(x[i]);
            }
            if let Some(j) = self.inputs.iter().position(|s| s == name) {
                return Some(u[j]);
            }
            self.params.iter().find(|p| p.0 == name).map(|p| p.1)
        };
        match self.graph.eval_many(&self.roots[..n], &env) {
            Ok(v) => out.copy_from_slice(&v),
            Err(_) => {
                self.failed.set(true);
                out.fill(f64::NAN);
            }
        }
    }
}

impl NmpcModel<f64> for Evaluated<'_> {
    fn rhs(&self, x: &[f64], u: &[f64], f: &mut [f64]) {
        self.eval(x, u, self.nx, f);
    }
    fn rhs_jac(&self, x: &[f64], u: &[f64], f: &mut [f64], jx: &mut [f64], ju: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        let mut all = vec![0.0; nx + nx * nx + nx * nu];
        self.eval(x, u, all.len(), &mut all);
        f.copy_from_slice(&all[..nx]);
        jx.copy_from_slice(&all[nx..nx + nx * nx]);
        ju.copy_from_slice(&all[nx + nx * nx..]);
    }
}

/// P of `terminal = riccati`: the DARE of (∂Φ/∂x, ∂Φ/∂u) at (x_op, u_op) with Q, R.
#[allow(clippy::too_many_arguments)]
fn riccati(
    decl: &ModelDecl,
    an: &Analysis,
    d: &NmpcData,
    x_op: &[f64],
    u_op: &[f64],
    at: &syn::Expr,
) -> syn::Result<Vec<f64>> {
    let (nx, nu) = (d.nx, d.nu);
    let mut params = Vec::new();
    for p in &decl.params {
        match decl.nominal.iter().find(|(n, _)| n == p) {
            Some((_, v)) => params.push((p.to_string(), *v)),
            None => {
                return Err(syn::Error::new_spanned(
                    at,
                    format!(
                        "`terminal = riccati` is computed at compile time and needs a value of the parameter `{p}`: \
                         declare it in `#[control_affine(parameters = [{p} = …])]`, or give `p = [..]`"
                    ),
                ));
            }
        }
    }
    let mut roots = d.rhs.clone();
    roots.extend(&d.jx);
    roots.extend(&d.ju);
    let model = Evaluated {
        graph: &an.model.graph,
        states: &an.model.states,
        inputs: &an.model.inputs,
        params: &params,
        roots,
        nx,
        nu,
        failed: core::cell::Cell::new(false),
    };
    let (mut a, mut b, mut xn) = (vec![0.0; nx * nx], vec![0.0; nx * nu], vec![0.0; nx]);
    let mut rk = vec![0.0; phi_work_len(nx, nu)];
    let ok = phi(
        &model,
        x_op,
        u_op,
        d.ts,
        d.substeps,
        &mut xn,
        Some((&mut a, &mut b)),
        &mut rk,
    );
    if !ok || model.failed.get() {
        return Err(syn::Error::new_spanned(
            at,
            "`terminal = riccati`: the model is not finite at the operating point, so Φ cannot be linearised there",
        ));
    }
    let diag = |w: &[f64]| {
        let n = w.len();
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            m[i * n + i] = w[i];
        }
        m
    };
    let (q, r) = (diag(&d.q), diag(&d.r));
    let (mut p, mut k) = (vec![0.0; nx * nx], vec![0.0; nu * nx]);
    let mut work = vec![0.0; mpc_runtime::riccati::dare_work_len(nx, nu)];
    mpc_runtime::riccati::dare(&a, &b, &q, &r, nx, nu, &mut p, &mut k, &mut work).map_err(|e| {
        syn::Error::new_spanned(
            at,
            format!("`terminal = riccati`: the Riccati equation of Φ linearised at the operating point has no solution ({e}); give `p = [..]` instead"),
        )
    })?;
    Ok(p)
}

/// Checks the keys against the model and builds the data.
pub fn synthesize(nm: &NmpcDecl, decl: &ModelDecl, an: &mut Analysis) -> syn::Result<NmpcData> {
    let (nx, nu) = (decl.nx(), decl.nu());
    let q = weights(&nm.q, nx, "the state weights `q`", false)?;
    let r = weights(&nm.r, nu, "the input weights `r`", true)?;
    let (u_min, u_max) = bounds(&nm.u_min, &nm.u_max, nu, "input limits")?;
    let (x_min, x_max) = bounds(&nm.x_min, &nm.x_max, nx, "state bounds")?;
    let (du_min, du_max) = rates(nm, nu)?;
    let x_op = an.x_op.clone();
    let u_op = decl
        .operating_input
        .as_ref()
        .map(|u| u.value.clone())
        .unwrap_or_else(|| vec![0.0; nu]);
    let x_ref = match &nm.x_ref {
        Some(v) => sized(v, nx, "the state reference `x_ref`")?,
        None => x_op.clone(),
    };
    let u_ref = match &nm.u_ref {
        Some(v) => sized(v, nu, "the input reference `u_ref`")?,
        None => u_op.clone(),
    };
    for (v, what) in [(&nm.x_ref, "x_ref"), (&nm.u_ref, "u_ref")] {
        if let Some(v) = v
            && v.value.iter().any(|x| !x.is_finite())
        {
            return Err(syn::Error::new_spanned(
                &v.expr,
                format!("`{what}` must be finite"),
            ));
        }
    }
    let mut xb = Vec::new();
    for i in 0..nx {
        if x_max[i] < NO_BOUND {
            xb.push((i, 1.0, x_max[i]));
        }
        if x_min[i] > -NO_BOUND {
            xb.push((i, -1.0, -x_min[i]));
        }
    }
    if let Some(soft) = &nm.soft
        && xb.is_empty()
    {
        return Err(syn::Error::new_spanned(
            &soft.expr,
            "`soft_penalty` softens the state bounds, but no finite `x_min`/`x_max` is given",
        ));
    }
    let (rhs, jx, ju) = symbolic(an);
    let mut d = NmpcData {
        ts: nm.ts,
        horizon: nm.horizon,
        substeps: nm.substeps,
        nx,
        nu,
        p: Vec::new(),
        p_source: "diag(q)",
        q,
        r,
        x_ref,
        u_ref,
        u_min,
        u_max,
        xb,
        du_min,
        du_max,
        soft: nm.soft.as_ref().map(|s| s.value),
        sqp_iterations: nm.sqp_iterations,
        tolerance: nm.tolerance,
        max_iterations: nm.max_iterations,
        rhs,
        jx,
        ju,
    };
    let diag = |w: &[f64]| {
        let mut m = vec![0.0; nx * nx];
        for i in 0..nx {
            m[i * nx + i] = w[i];
        }
        m
    };
    d.p = match &nm.terminal {
        Terminal::Stage => diag(&d.q),
        Terminal::Diagonal(p) => {
            d.p_source = "diag(p)";
            diag(&weights(p, nx, "the terminal weights `p`", false)?)
        }
        Terminal::Riccati(at) => {
            d.p_source = "the discrete Riccati equation of Φ linearised at the operating point";
            riccati(decl, an, &d, &x_op, &u_op, at)?
        }
    };
    Ok(d)
}
