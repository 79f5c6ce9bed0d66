//! Symbolic analysis of a control-affine model ẋ = f(x) + g(x)u, y = h(x): Lie derivatives
//! L_f^k h_i and L_gj L_f^k h_i, the (vector) relative degree, the decoupling matrix
//! A(x) = [L_gj L_f^(r_i−1) h_i] and b(x) = [L_f^(r_i) h_i], the normal-form coordinates
//! z = (h, L_f h, …) (2.171), the zero dynamics, and the compile-time checks that refuse a model
//! whose law cannot exist (relative degree undefined, A(x) singular everywhere or at the operating
//! point, unstable zero dynamics unless allowed). For one input, also the test for exact state
//! linearisability (rank and involutivity of the distributions of ad_f^k g).

use crate::expr::jet::{JetProgram, MAX_JET_ORDER};
use crate::expr::{ExprId, Graph};
use crate::parse::ctxt::Ctxt;
use crate::parse::model::{Derivatives, Form, ModelDecl};
use nalgebra::DMatrix;
use quote::ToTokens;
use syn::Expr;
use syn::visit::Visit;

/// The model as expressions of one graph.
pub struct Model {
    /// The arena holding every expression below.
    pub graph: Graph,
    /// State names, in order.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Parameter names (the struct's fields).
    pub params: Vec<String>,
    /// f(x), n entries.
    pub f: Vec<ExprId>,
    /// g(x) by columns: `g[j]` is the vector field of input j (n entries).
    pub g: Vec<Vec<ExprId>>,
    /// h(x), p entries.
    pub h: Vec<ExprId>,
    /// The mechanical form's M(q), C(q, q̇), g(q) (2.154), if declared so.
    pub mechanical: Option<Mechanical>,
}

/// M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (2.154) as expressions.
pub struct Mechanical {
    /// M(q), nq × nq.
    pub mass: Vec<Vec<ExprId>>,
    /// C(q, q̇), nq × nq.
    pub coriolis: Vec<Vec<ExprId>>,
    /// g(q).
    pub gravity: Vec<ExprId>,
    /// Velocity names q̇ (the second half of the state).
    pub velocity: Vec<String>,
}

/// The derivative chain of one output.
pub struct OutputChain {
    /// Relative degree r_i: the first k with L_g L_f^(k−1) h_i ≢ 0.
    pub r: usize,
    /// L_f^k h_i for k = 0 ..= r (the last entry is b_i(x)).
    pub lie: Vec<ExprId>,
    /// Row i of the decoupling matrix: L_gj L_f^(r−1) h_i for every input j.
    pub decoupling_row: Vec<ExprId>,
}

/// Exact state linearisability of a single-input model at the operating point.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearizability {
    /// `rank [g, ad_f g, …, ad_f^(n−1) g](x*)`.
    pub rank: usize,
    /// Whether span{g, …, ad_f^(n−2) g} is involutive, with constant rank, on a neighbourhood
    /// of x* (checked at x* and at random points around it, not at x* alone).
    pub involutive: bool,
}

/// Everything the synthesis and the emitter need.
pub struct Analysis {
    /// The model.
    pub model: Model,
    /// One chain per output.
    pub chains: Vec<OutputChain>,
    /// det A(x), when computed symbolically (up to 4 inputs).
    pub det: Option<ExprId>,
    /// Magnitudes S_ij(x) ≥ |a_ij(x)| of the entries of A(x), row by row
    /// (analyse/magnitude.rs): the law refuses det A small relative to them.
    pub magnitude: Vec<Vec<ExprId>>,
    /// n − Σ r_i.
    pub zero_dynamics: usize,
    /// Eigenvalues (re, im) of the linearised zero dynamics at the operating point, when checked.
    pub zero_dynamics_eigenvalues: Option<Vec<(f64, f64)>>,
    /// Exact state linearisability (one input only, when decidable at the operating point).
    pub linearizability: Option<Linearizability>,
    /// The operating point used for the checks (declared, or the origin).
    pub x_op: Vec<f64>,
    /// The Taylor-mode program of the flow of f and the outputs, when z = Φ(x) and b(x) are
    /// emitted in Taylor mode (`derivatives = taylor`, or `auto` above [`TAYLOR_ABOVE`]
    /// operations); `None`: they are emitted as symbolic expressions.
    pub jet: Option<JetProgram>,
}

impl Analysis {
    /// Relative degrees r_i.
    pub fn relative_degree(&self) -> Vec<usize> {
        self.chains.iter().map(|c| c.r).collect()
    }
    /// Σ r_i, the size of the normal-form coordinates z.
    pub fn nz(&self) -> usize {
        self.chains.iter().map(|c| c.r).sum()
    }
}

/// Finds an input identifier used in an expression (f, g, h must not depend on the inputs).
struct FindIdent<'a> {
    names: &'a [syn::Ident],
    found: Option<syn::Ident>,
}

impl<'ast> Visit<'ast> for FindIdent<'_> {
    fn visit_expr_path(&mut self, p: &'ast syn::ExprPath) {
        if self.found.is_none()
            && let Some(id) = p.path.get_ident()
            && self.names.contains(id)
        {
            self.found = Some(id.clone());
        }
    }
}

fn parse_expr(
    cx: &Ctxt,
    graph: &mut Graph,
    e: &Expr,
    known: &[String],
    decl: &ModelDecl,
    what: &str,
) -> Option<ExprId> {
    let mut finder = FindIdent {
        names: &decl.inputs,
        found: None,
    };
    finder.visit_expr(e);
    if let Some(u) = finder.found {
        cx.error_spanned_by(
            &u,
            format!(
                "`{u}` is an input, but {what} may depend only on the state and the parameters: the model is \
                 control-affine, ẋ = f(x) + g(x)u, so the input enters only through the columns of `g`"
            ),
        );
        return None;
    }
    // Every subexpression must be finite at the declared operating point (parameters at their
    // nominal values; those without one are not checked).
    let op = decl.operating_point.as_ref().map(|p| &p.value[..]);
    let at = |name: &str| {
        let state = decl.states.iter().position(|s| s == name);
        match (state, op) {
            (Some(i), Some(x)) => x.get(i).copied(),
            (Some(_), None) => None,
            _ => decl
                .nominal
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| *v),
        }
    };
    let id = cx.ok(graph.parse_at(e, known, &at))?;
    Some(graph.simplify(id))
}

/// Symbolic determinant by Laplace expansion (small matrices only).
pub fn det(graph: &mut Graph, m: &[Vec<ExprId>]) -> ExprId {
    let n = m.len();
    match n {
        0 => graph.constant(1.0),
        1 => m[0][0],
        2 => {
            let a = graph.mul(m[0][0], m[1][1]);
            let b = graph.mul(m[0][1], m[1][0]);
            let d = graph.sub(a, b);
            graph.simplify(d)
        }
        _ => {
            let mut acc = graph.constant(0.0);
            for j in 0..n {
                let minor = minor(m, 0, j);
                let dm = det(graph, &minor);
                let t = graph.mul(m[0][j], dm);
                acc = if j % 2 == 0 {
                    graph.add(acc, t)
                } else {
                    graph.sub(acc, t)
                };
            }
            graph.simplify(acc)
        }
    }
}

fn minor(m: &[Vec<ExprId>], row: usize, col: usize) -> Vec<Vec<ExprId>> {
    m.iter()
        .enumerate()
        .filter(|(i, _)| *i != row)
        .map(|(_, r)| {
            r.iter()
                .enumerate()
                .filter(|(j, _)| *j != col)
                .map(|(_, v)| *v)
                .collect()
        })
        .collect()
}

/// Symbolic inverse adj(M)/det(M) (small matrices only), and det(M).
pub fn inverse(graph: &mut Graph, m: &[Vec<ExprId>]) -> (Vec<Vec<ExprId>>, ExprId) {
    let n = m.len();
    let d = det(graph, m);
    let mut inv = vec![vec![d; n]; n];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, entry) in row.iter_mut().enumerate() {
            // (M⁻¹)_ij = (−1)^(i+j) det(minor_ji) / det M
            let c = if n == 1 {
                graph.constant(1.0)
            } else {
                let mn = minor(m, j, i);
                det(graph, &mn)
            };
            let c = if (i + j) % 2 == 1 { graph.neg(c) } else { c };
            let q = graph.div(c, d);
            *entry = graph.simplify(q);
        }
    }
    (inv, d)
}

/// Budget of the code emitted symbolically for one output: the decoupling row L_g L_f^(r−1) h
/// always, and L_f^k h for k ≤ r with `derivatives = symbolic`, in operations with every shared
/// subterm counted once. Beyond it the model is refused with an error on the output, before rustc
/// is handed code it cannot compile in reasonable time.
pub const MAX_EMITTED_OPS: usize = 50_000;

/// With `derivatives = auto` (the default), z = Φ(x) and b(x) are emitted symbolically up to this
/// many operations (shared subterms once) and in Taylor mode (`mpc_codegen::expr::jet`) above:
/// symbolic derivatives of nested functions grow by a constant factor per order (about 3× for
/// the chain of `tests/feedback_deep_chain.rs`), the Taylor program's code does not grow with
/// the order at all (O(size of f and h)) and runs in O(size · r²).
pub const TAYLOR_ABOVE: usize = 2_000;

/// Budget of the compile-time symbolic derivation of one output (L_f^k h for k ≤ r and the
/// decoupling row, shared subterms once), whatever is emitted: the relative degree, the
/// decoupling matrix and the checks at the operating point are derived symbolically. Beyond it
/// the model is refused with an error on the output (a relative-degree-10 chain of nested
/// functions takes 163,000; 11 would take 771,000 and several seconds).
pub const MAX_DERIVED_OPS: usize = 400_000;

/// Maximum number of joints of the mechanical form (M(q)⁻¹ is formed by cofactors for the
/// analysis; the emitted law (2.158) never inverts M).
pub const MAX_JOINTS: usize = 4;

/// Builds the symbolic model. Every unknown identifier, unsupported function or input used in
/// f/g/h is reported into `cx`.
pub fn build_model(cx: &Ctxt, decl: &ModelDecl) -> Option<Model> {
    let mut graph = Graph::new();
    let states: Vec<String> = decl.states.iter().map(|s| s.to_string()).collect();
    let inputs: Vec<String> = decl.inputs.iter().map(|s| s.to_string()).collect();
    let params: Vec<String> = decl.params.iter().map(|s| s.to_string()).collect();
    let known: Vec<String> = states.iter().chain(params.iter()).cloned().collect();
    let n = states.len();
    let parse = |graph: &mut Graph, e: &Expr, what: &str| {
        parse_expr(cx, graph, e, &known, decl, what).unwrap_or_else(|| graph.constant(0.0))
    };
    let h: Vec<ExprId> = decl
        .outputs
        .iter()
        .map(|e| parse(&mut graph, e, "an output h(x)"))
        .collect();
    let (f, g, mechanical) = match &decl.form {
        Form::General { f, g, .. } => {
            let f: Vec<ExprId> = f.iter().map(|e| parse(&mut graph, e, "f(x)")).collect();
            let rows: Vec<Vec<ExprId>> = g
                .iter()
                .map(|r| r.iter().map(|e| parse(&mut graph, e, "g(x)")).collect())
                .collect();
            let m = inputs.len();
            let cols = (0..m)
                .map(|j| (0..n).map(|i| rows[i][j]).collect())
                .collect();
            (f, cols, None)
        }
        Form::Mechanical {
            position,
            velocity,
            mass,
            coriolis,
            gravity,
            ..
        } => {
            let nq = position.len();
            if nq > MAX_JOINTS {
                cx.error_spanned_by(
                    &decl.item.ident,
                    format!(
                        "the mechanical form supports up to {MAX_JOINTS} joints (this model has {nq}); declare \
                         the general form ẋ = f(x) + g(x)u instead"
                    ),
                );
                return None;
            }
            let mat = |graph: &mut Graph, m: &[Vec<Expr>], what: &str| -> Vec<Vec<ExprId>> {
                m.iter()
                    .map(|r| r.iter().map(|e| parse(graph, e, what)).collect())
                    .collect()
            };
            let mass = mat(&mut graph, mass, "the inertia matrix M(q)");
            let coriolis = mat(&mut graph, coriolis, "the Coriolis matrix C(q, q̇)");
            let gravity: Vec<ExprId> = gravity
                .iter()
                .map(|e| parse(&mut graph, e, "the gravity vector g(q)"))
                .collect();
            if cx.has_errors() {
                return None;
            }
            check_mass_matrix(cx, decl, &mut graph, &mass)?;
            // (2.156): q̇ = v, v̇ = M⁻¹(q)(τ − C(q, v)v − g(q)).
            let (minv, _) = inverse(&mut graph, &mass);
            let vel: Vec<ExprId> = velocity.iter().map(|v| graph.var(&v.to_string())).collect();
            let mut f: Vec<ExprId> = vel.clone();
            let mut rhs = Vec::with_capacity(nq);
            for i in 0..nq {
                let mut acc = gravity[i];
                for (j, &vj) in vel.iter().enumerate() {
                    let t = graph.mul(coriolis[i][j], vj);
                    acc = graph.add(acc, t);
                }
                rhs.push(graph.neg(acc));
            }
            for row in minv.iter().take(nq) {
                let mut acc = graph.constant(0.0);
                for (j, &r) in rhs.iter().enumerate() {
                    let t = graph.mul(row[j], r);
                    acc = graph.add(acc, t);
                }
                f.push(graph.simplify(acc));
            }
            let zero = graph.constant(0.0);
            let g = (0..nq)
                .map(|j| {
                    let mut col = vec![zero; nq];
                    col.extend(minv.iter().map(|row| row[j]));
                    col
                })
                .collect();
            let mech = Mechanical {
                mass,
                coriolis,
                gravity,
                velocity: velocity.iter().map(|v| v.to_string()).collect(),
            };
            (f, g, Some(mech))
        }
    };
    if cx.has_errors() {
        return None;
    }
    Some(Model {
        graph,
        states,
        inputs,
        params,
        f,
        g,
        h,
        mechanical,
    })
}

/// The inertia matrix M(q) of (2.154) must be symmetric (as an expression), not singular for
/// every q, and positive definite at the operating point (declared, or q = 0) for the nominal
/// parameters (or, without them, for one of the trial sets).
fn check_mass_matrix(
    cx: &Ctxt,
    decl: &ModelDecl,
    gr: &mut Graph,
    mass: &[Vec<ExprId>],
) -> Option<()> {
    let Form::Mechanical {
        mass: exprs,
        mass_expr,
        ..
    } = &decl.form
    else {
        return Some(());
    };
    let nq = mass.len();
    for i in 0..nq {
        for j in i + 1..nq {
            let d = gr.sub(mass[i][j], mass[j][i]);
            let d = gr.simplify(d);
            if !gr.is_zero(d) {
                cx.error_spanned_by(
                    &exprs[i][j],
                    format!(
                        "the inertia matrix M(q) must be symmetric, but M[{i}][{j}] = {} and M[{j}][{i}] = {}; an \
                         inertia matrix is the Hessian of the kinetic energy ½q̇ᵀM(q)q̇",
                        gr.to_math(mass[i][j]),
                        gr.to_math(mass[j][i])
                    ),
                );
                return None;
            }
        }
    }
    let d = det(gr, mass);
    let whole = mass_expr.to_token_stream();
    if gr.is_zero(d) {
        cx.error_spanned_by(
            &whole,
            "the inertia matrix M(q) is singular for every q (det M ≡ 0): the joint accelerations \
             q̈ = M⁻¹(τ − C q̇ − g) are undefined; an inertia matrix is positive definite",
        );
        return None;
    }
    let states: Vec<String> = decl.states.iter().map(|s| s.to_string()).collect();
    let x_op = decl
        .operating_point
        .as_ref()
        .map(|p| p.value.clone())
        .unwrap_or_else(|| vec![0.0; states.len()]);
    let flat: Vec<ExprId> = mass.iter().flatten().copied().collect();
    let mut last = None;
    for t in param_trials(decl) {
        let env = with_states(&t, &states, &x_op);
        let Ok(v) = eval_all(gr, &flat, &env) else {
            return Some(());
        };
        let mm = DMatrix::from_row_slice(nq, nq, &v);
        if mm.clone().cholesky().is_some() {
            return Some(());
        }
        last = Some(mm.symmetric_eigenvalues());
    }
    let Some(eig) = last else {
        return Some(());
    };
    cx.error_spanned_by(
        whole,
        format!(
            "the inertia matrix M(q) is not positive definite at {} (eigenvalues {}{}): the kinetic energy \
             ½q̇ᵀM(q)q̇ must be positive for every q̇ ≠ 0",
            if decl.operating_point.is_some() { "the operating point" } else { "q = 0" },
            eig.iter()
                .map(|v| format!("{}", round(*v)))
                .collect::<Vec<_>>()
                .join(", "),
            if decl.params.is_empty() {
                String::new()
            } else {
                " for the parameter values tried".to_string()
            }
        ),
    );
    None
}

/// The span to blame for output `i`.
fn output_token(decl: &ModelDecl, i: usize) -> proc_macro2::TokenStream {
    match &decl.output_expr {
        Some(_) => decl.outputs[i].to_token_stream(),
        None => decl.item.ident.to_token_stream(),
    }
}

/// Runs the whole analysis; every error spanned on the user's tokens, all collected.
pub fn analyse(decl: &ModelDecl) -> syn::Result<Analysis> {
    let cx = Ctxt::new();
    let result = analyse_in(&cx, decl);
    cx.check()?;
    result.ok_or_else(|| syn::Error::new(decl.span, "the model could not be analysed"))
}

fn analyse_in(cx: &Ctxt, decl: &ModelDecl) -> Option<Analysis> {
    let mut model = build_model(cx, decl)?;
    let n = model.states.len();
    let m = model.inputs.len();
    let chains = output_chains(cx, decl, &mut model)?;
    let (det, magnitude) = check_decoupling(cx, decl, &mut model, &chains)?;
    let x_op = decl
        .operating_point
        .as_ref()
        .map(|p| p.value.clone())
        .unwrap_or_else(|| vec![0.0; n]);
    let nz: usize = chains.iter().map(|c| c.r).sum();
    let zero_dynamics = n.saturating_sub(nz);
    let env_names: Vec<(String, f64)> = decl
        .nominal
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .chain(model.states.iter().cloned().zip(x_op.iter().copied()))
        .collect();
    let jet = taylor_program(cx, decl, &model, &chains, &x_op)?;
    let zero_dynamics_eigenvalues = if zero_dynamics > 0 && !decl.allow_non_minimum_phase {
        Some(check_zero_dynamics(
            cx, decl, &mut model, &chains, &env_names, nz,
        )?)
    } else {
        None
    };

    // Exact state linearisability, one input (beyond the seed's scope).
    let linearizability = if m == 1 {
        state_linearizability(&mut model, &env_names)
    } else {
        None
    };

    Some(Analysis {
        model,
        chains,
        det,
        magnitude,
        zero_dynamics,
        zero_dynamics_eigenvalues,
        linearizability,
        x_op,
        jet,
    })
}

/// Relative degree: differentiate each output along f until an input appears (2.166)–(2.170),
/// within the budgets [`MAX_DERIVED_OPS`] and [`MAX_EMITTED_OPS`], checked against `expect_relative_degree`; the zero
/// tests sample around the operating point and the nominal parameters too.
fn output_chains(cx: &Ctxt, decl: &ModelDecl, model: &mut Model) -> Option<Vec<OutputChain>> {
    let n = model.states.len();
    let gr = &mut model.graph;
    let centre: Vec<(String, f64)> = decl
        .nominal
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .chain(
            decl.operating_point
                .iter()
                .flat_map(|p| model.states.iter().cloned().zip(p.value.iter().copied())),
        )
        .collect();
    gr.set_zero_test_centre(&centre);
    let mut chains = Vec::new();
    for (i, &hi) in model.h.iter().enumerate() {
        let mut lie = vec![hi];
        let mut phi = hi;
        let mut found = None;
        for k in 0..n {
            let row: Vec<ExprId> = model
                .g
                .iter()
                .map(|gj| gr.lie_derivative(phi, gj, &model.states))
                .collect();
            let mut nonzero = false;
            let row: Vec<ExprId> = row
                .into_iter()
                .map(|e| {
                    if gr.is_zero(e) {
                        gr.constant(0.0)
                    } else {
                        nonzero = true;
                        e
                    }
                })
                .collect();
            let next = gr.lie_derivative(phi, &model.f, &model.states);
            lie.push(next);
            if !chain_within_budget(cx, decl, gr, i, &lie, &row, hi) {
                return None;
            }
            if nonzero {
                found = Some((k + 1, row));
                break;
            }
            phi = next;
        }
        match found {
            Some((r, row)) => chains.push(OutputChain {
                r,
                lie,
                decoupling_row: row,
            }),
            None => {
                cx.error_spanned_by(
                    output_token(decl, i),
                    format!(
                        "the relative degree of output {} (y = {}) is not defined: no input appears in its first {n} \
                         derivatives (L_g L_f^k h ≡ 0 for k = 0 … {}), so no input can steer it; choose an output the \
                         inputs reach",
                        i + 1,
                        gr.to_math(hi),
                        n - 1
                    ),
                );
                return None;
            }
        }
    }
    let r: Vec<usize> = chains.iter().map(|c| c.r).collect();
    if let Some(exp) = &decl.expect_relative_degree
        && exp.value != r
    {
        let mut derivation = String::new();
        for (i, c) in chains.iter().enumerate() {
            derivation.push_str(&format!(
                "; output {}: r = {} (y^({}) = {} + [{}]·u)",
                i + 1,
                c.r,
                c.r,
                gr.to_math(c.lie[c.r]),
                c.decoupling_row
                    .iter()
                    .map(|e| gr.to_math(*e))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        cx.error_spanned_by(
            &exp.expr,
            format!(
                "expected relative degree {}, but the derivation gives {}{}",
                fmt_list(&exp.value),
                fmt_list(&r),
                derivation
            ),
        );
    }
    Some(chains)
}

/// The budgets of one output's chain up to L_f^(k+1) h (`lie`) with the decoupling row `row`:
/// [`MAX_DERIVED_OPS`] for the derivation, [`MAX_EMITTED_OPS`] for what is emitted
/// symbolically. Reports the first exceeded into `cx`.
fn chain_within_budget(
    cx: &Ctxt,
    decl: &ModelDecl,
    gr: &Graph,
    i: usize,
    lie: &[ExprId],
    row: &[ExprId],
    hi: ExprId,
) -> bool {
    let k = lie.len() - 1;
    let roots: Vec<ExprId> = lie.iter().chain(row).copied().collect();
    let ops = gr.count_dag_ops(&roots);
    let row_ops = gr.count_dag_ops(row);
    let symbolic = decl.derivatives == Derivatives::Symbolic;
    let y = format!("output {} (y = {})", i + 1, gr.to_math_within(hi, 60));
    let msg = if ops > MAX_DERIVED_OPS {
        format!(
            "the derivatives of {y} are too large to derive: up to L_f^{k} h they take {ops} operations, beyond \
             the budget of {MAX_DERIVED_OPS} operations per output (`mpc_codegen::analyse::lie::MAX_DERIVED_OPS`); \
             each derivative of nested functions multiplies their size, so choose an output of lower relative \
             degree or simpler dynamics"
        )
    } else if row_ops > MAX_EMITTED_OPS {
        format!(
            "the decoupling row of {y} (L_g L_f^{} h) is too large to emit: {row_ops} operations, beyond the \
             budget of {MAX_EMITTED_OPS} operations per output (`mpc_codegen::analyse::lie::MAX_EMITTED_OPS`); \
             choose an output of lower relative degree or simpler input vector fields",
            k - 1
        )
    } else if symbolic && ops > MAX_EMITTED_OPS {
        format!(
            "the derivatives of {y} are too large to emit symbolically: up to L_f^{k} h they take {ops} operations, \
             beyond the budget of {MAX_EMITTED_OPS} operations per output \
             (`mpc_codegen::analyse::lie::MAX_EMITTED_OPS`); `derivatives = taylor` (or `auto`, the default) \
             evaluates them in Taylor mode, whose code does not grow with the order"
        )
    } else {
        return true;
    };
    cx.error_spanned_by(output_token(decl, i), msg);
    false
}

/// Whether z = Φ(x) and b(x) are emitted in Taylor mode, and its program: `derivatives = taylor`,
/// or `auto` with the symbolic expressions above [`TAYLOR_ABOVE`] operations. The program is
/// checked against the symbolic derivatives at the operating point and three points around it
/// (an internal consistency check: a disagreement is reported, never emitted).
fn taylor_program(
    cx: &Ctxt,
    decl: &ModelDecl,
    model: &Model,
    chains: &[OutputChain],
    x_op: &[f64],
) -> Option<Option<JetProgram>> {
    let roots: Vec<ExprId> = chains.iter().flat_map(|c| c.lie.iter().copied()).collect();
    let order = chains.iter().map(|c| c.r).max().unwrap_or(0) + 1;
    let taylor = order <= MAX_JET_ORDER
        && match decl.derivatives {
            Derivatives::Symbolic => false,
            Derivatives::Taylor => true,
            Derivatives::Auto => model.graph.count_dag_ops(&roots) > TAYLOR_ABOVE,
        };
    if !taylor {
        return Some(None);
    }
    let jet = JetProgram::lower(&model.graph, &model.states, &model.f, &model.h);
    let param = |p: &str| {
        decl.nominal
            .iter()
            .find(|(k, _)| *k == p)
            .map_or(1.0, |(_, v)| *v)
    };
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    for trial in 0..4 {
        let x: Vec<f64> = x_op
            .iter()
            .map(|v| {
                if trial == 0 {
                    *v
                } else {
                    v + 0.1 * unit(&mut seed)
                }
            })
            .collect();
        let env: Vec<(String, f64)> = with_states(
            &model
                .params
                .iter()
                .map(|p| (p.clone(), param(p)))
                .collect::<Vec<_>>(),
            &model.states,
            &x,
        );
        let series = jet.eval(&x, &param, order);
        for (i, c) in chains.iter().enumerate() {
            for (k, &e) in c.lie.iter().enumerate() {
                let Ok(sym) = eval_all(&model.graph, &[e], &env).map(|v| v[0]) else {
                    continue;
                };
                let tay = series[i][k];
                if sym.is_finite()
                    && sym.abs() < 1e12
                    && ((tay - sym).abs() > 1e-6 * (1.0 + sym.abs()) || tay.is_nan())
                {
                    cx.error_spanned_by(
                        output_token(decl, i),
                        format!(
                            "internal check failed: the Taylor-mode L_f^{k} h_{} is {tay} at x = {x:?}, the symbolic \
                             derivative {sym}; please report it — `derivatives = symbolic` emits the symbolic \
                             expressions instead",
                            i + 1
                        ),
                    );
                    return None;
                }
            }
        }
    }
    Some(Some(jet))
}

/// The span to blame for the decoupling matrix: the outputs, or the struct.
fn outputs_token(decl: &ModelDecl) -> proc_macro2::TokenStream {
    decl.output_expr
        .as_ref()
        .map(|e| e.to_token_stream())
        .unwrap_or_else(|| decl.item.ident.to_token_stream())
}

/// Decoupling matrix: refused when singular everywhere (det A ≡ 0; or, by the run-time rule
/// of `mpc_runtime::feedback::solve_decoupling`, at every state tried), or at the operating
/// point (exactly, or by that same rule). Returns det A (up to 4 inputs) and the magnitudes of
/// the entries of A that the rule compares it with (analyse/magnitude.rs).
fn check_decoupling(
    cx: &Ctxt,
    decl: &ModelDecl,
    model: &mut Model,
    chains: &[OutputChain],
) -> Option<(Option<ExprId>, Vec<Vec<ExprId>>)> {
    let m = model.inputs.len();
    let gr = &mut model.graph;
    let a: Vec<Vec<ExprId>> = chains.iter().map(|c| c.decoupling_row.clone()).collect();
    let flat_a: Vec<ExprId> = a.iter().flatten().copied().collect();
    let flat_s = super::magnitude::magnitudes(gr, &flat_a, &model.states);
    let magnitude: Vec<Vec<ExprId>> = flat_s.chunks(m.max(1)).map(|c| c.to_vec()).collect();
    let det = if m <= 4 && a.len() == m {
        Some(det(gr, &a))
    } else {
        None
    };
    let a_text = |gr: &Graph| {
        let rows: Vec<String> = a
            .iter()
            .map(|r| {
                format!(
                    "[{}]",
                    r.iter()
                        .map(|e| gr.to_math(*e))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
            .collect();
        format!("[{}]", rows.join(", "))
    };
    if let Some(d) = det
        && m > 1
        && gr.is_zero(d)
    {
        cx.error_spanned_by(
            outputs_token(decl),
            format!(
                "the decoupling matrix A(x) = {} is singular for every state (det A ≡ 0): the inputs cannot set \
                 these outputs independently, so no law u = A(x)⁻¹(v − b(x)) exists; choose other outputs \
                 (for a unicycle, a point ahead of the wheel axle instead of its centre)",
                a_text(gr)
            ),
        );
        return None;
    }
    let trials = param_trials(decl);
    let tol = decl.singular_tolerance;
    let x_op = decl
        .operating_point
        .as_ref()
        .map(|p| p.value.clone())
        .unwrap_or_else(|| vec![0.0; model.states.len()]);
    // Singular everywhere by the run-time rule: at every state tried around x*.
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let (mut tried, mut worst) = (0usize, 0.0f64);
    for k in 0..SINGULAR_PROBES {
        let x: Vec<f64> = x_op.iter().map(|v| v + unit(&mut rng)).collect();
        let env = with_states(&trials[k % trials.len()], &model.states, &x);
        match ratio_at(gr, &flat_a, &flat_s, m, &env, tol) {
            Some(Err(r)) => {
                tried += 1;
                worst = worst.max(r.abs());
            }
            Some(Ok(())) => {
                return check_at_operating_point(cx, decl, gr, &a, &flat_s, det, &trials)
                    .map(|()| (det, magnitude));
            }
            None => {}
        }
    }
    if tried > 0 {
        cx.error_spanned_by(
            outputs_token(decl),
            format!(
                "the decoupling matrix A(x) = {} is singular at every one of the {tried} states tried around the \
                 operating point (or the origin): det A relative to the magnitudes of its entries is at most {}, \
                 below `singular_tolerance` = {tol:e}, so the law u = A(x)⁻¹(v − b(x)) would refuse them all; \
                 choose other outputs",
                a_text(gr),
                if worst == 0.0 { "0".to_string() } else { format!("{worst:e}") }
            ),
        );
        return None;
    }
    check_at_operating_point(cx, decl, gr, &a, &flat_s, det, &trials).map(|()| (det, magnitude))
}

/// How many random states `check_decoupling` tries for "singular everywhere".
const SINGULAR_PROBES: usize = 8;

/// The operating point: det A(x*) ≡ 0 symbolically, or singular by the run-time rule for every
/// parameter set tried.
fn check_at_operating_point(
    cx: &Ctxt,
    decl: &ModelDecl,
    gr: &mut Graph,
    a: &[Vec<ExprId>],
    flat_s: &[ExprId],
    det: Option<ExprId>,
    trials: &[Vec<(String, f64)>],
) -> Option<()> {
    let Some(op) = decl.operating_point.as_ref() else {
        return Some(());
    };
    let states: Vec<String> = decl.states.iter().map(|s| s.to_string()).collect();
    if let Some(d) = det {
        let mut at = d;
        for (s, v) in states.iter().zip(&op.value) {
            let c = gr.constant(*v);
            at = gr.substitute(at, s, c);
        }
        let at = gr.simplify(at);
        if gr.is_zero(at) {
            cx.error_spanned_by(
                &op.expr,
                format!(
                    "the decoupling matrix is singular at the operating point: det A(x*) = 0 for every value of the \
                     parameters (det A(x) = {}), so the law u = A(x)⁻¹(v − b(x)) is undefined there; choose another \
                     operating point or other outputs",
                    gr.to_math(d)
                ),
            );
            return None;
        }
    }
    let flat_a: Vec<ExprId> = a.iter().flatten().copied().collect();
    let m = a.len();
    let mut worst = None;
    for t in trials {
        let env = with_states(t, &states, &op.value);
        match ratio_at(gr, &flat_a, flat_s, m, &env, decl.singular_tolerance) {
            Some(Ok(())) | None => return Some(()),
            Some(Err(r)) => worst = Some(r),
        }
    }
    let Some(r) = worst else {
        return Some(());
    };
    let det_text = det
        .map(|d| format!(" (det A(x) = {})", gr.to_math(d)))
        .unwrap_or_default();
    cx.error_spanned_by(
        &op.expr,
        format!(
            "the decoupling matrix is singular at the operating point: det A(x*) relative to the magnitudes of the \
             entries of A is {:e}, below `singular_tolerance` = {:e}{det_text}, so the law u = A(x)⁻¹(v − b(x)) \
             would refuse this state at run time (a value such as cos(π/2) = 6e-17 is zero up to rounding); choose \
             another operating point or other outputs",
            r.abs(),
            decl.singular_tolerance
        ),
    );
    None
}

/// The run-time rule at one point: `Some(Ok)` accepted, `Some(Err(ratio))` refused, `None` when
/// A or its magnitudes are not finite there.
fn ratio_at(
    gr: &Graph,
    flat_a: &[ExprId],
    flat_s: &[ExprId],
    m: usize,
    env: &[(String, f64)],
    tol: f64,
) -> Option<Result<(), f64>> {
    let mut av = eval_all(gr, flat_a, env).ok()?;
    let sv = eval_all(gr, flat_s, env).ok()?;
    let mut w = vec![1.0; m];
    match mpc_runtime::feedback::solve_decoupling(&mut av, &sv, m, &mut w, tol) {
        Ok(()) => Some(Ok(())),
        Err(mpc_runtime::feedback::FeedbackError::SingularDecoupling { ratio, .. }) => {
            Some(Err(ratio))
        }
        Err(_) => None,
    }
}

/// Parameter values for compile-time checks: the nominal values, and for parameters without
/// one a few distinct trial values (a check refuses only if it fails for every set).
fn param_trials(decl: &ModelDecl) -> Vec<Vec<(String, f64)>> {
    let missing: Vec<String> = decl
        .params
        .iter()
        .filter(|p| !decl.nominal.iter().any(|(k, _)| k == *p))
        .map(|p| p.to_string())
        .collect();
    let nominal: Vec<(String, f64)> = decl
        .nominal
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .collect();
    if missing.is_empty() {
        return vec![nominal];
    }
    [1.0, 0.618_033_988_749_895, 1.732_050_807_568_877]
        .iter()
        .map(|base| {
            let mut t = nominal.clone();
            for (k, p) in missing.iter().enumerate() {
                t.push((p.clone(), base * (1.0 + 0.1 * k as f64)));
            }
            t
        })
        .collect()
}

/// `params` followed by the states at `x`.
fn with_states(params: &[(String, f64)], states: &[String], x: &[f64]) -> Vec<(String, f64)> {
    params
        .iter()
        .cloned()
        .chain(states.iter().cloned().zip(x.iter().copied()))
        .collect()
}

/// A deterministic pseudo-random number in [−1, 1) (xorshift).
fn unit(s: &mut u64) -> f64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    (*s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Eigenvalues of the zero dynamics at the operating point within this margin (relative to
/// 1 + the largest modulus) of the imaginary axis are on it: the linearisation cannot show
/// asymptotic stability (a double 0 is computed only to about √ε).
const IMAGINARY_AXIS_MARGIN: f64 = 1e-6;

/// Zero dynamics at the operating point: refused unless asymptotically stable (every
/// eigenvalue of the linearisation in the open left half-plane), unless allowed.
fn check_zero_dynamics(
    cx: &Ctxt,
    decl: &ModelDecl,
    model: &mut Model,
    chains: &[OutputChain],
    env: &[(String, f64)],
    nz: usize,
) -> Option<Vec<(f64, f64)>> {
    let n = model.states.len();
    let zero_dynamics = n - nz;
    let span = decl
        .operating_point
        .as_ref()
        .map(|p| syn::spanned::Spanned::span(&p.expr))
        .unwrap_or(decl.span);
    let eigs = match zero_dynamics_eigs(model, chains, env) {
        Ok(eigs) => eigs,
        Err(why) => {
            cx.error_at(
                decl.span,
                format!(
                    "{zero_dynamics} state{} of zero dynamics remain (n − Σr = {n} − {nz}), and their stability \
                     at the operating point cannot be checked: {why}; or accept them unchecked with \
                     `allow_non_minimum_phase = true`",
                    if zero_dynamics == 1 { "" } else { "s" }
                ),
            );
            return None;
        }
    };
    let margin = IMAGINARY_AXIS_MARGIN
        * (1.0 + eigs.iter().fold(0.0f64, |s, (re, im)| s.max(re.hypot(*im))));
    let unstable: Vec<&(f64, f64)> = eigs.iter().filter(|(re, _)| *re > margin).collect();
    let on_axis: Vec<&(f64, f64)> = eigs.iter().filter(|(re, _)| re.abs() <= margin).collect();
    let which = if !unstable.is_empty() {
        format!(
            "is non-minimum-phase: its {zero_dynamics}-dimensional zero dynamics (the motion left when the outputs \
             are held) linearised at the operating point have the unstable eigenvalue{} {}, so the linearising law \
             would drive the hidden states away",
            if unstable.len() == 1 { "" } else { "s" },
            fmt_eigs(&unstable)
        )
    } else if !on_axis.is_empty() {
        format!(
            "is not known to be minimum-phase: its {zero_dynamics}-dimensional zero dynamics (the motion left when \
             the outputs are held) linearised at the operating point have the eigenvalue{} {} on the imaginary \
             axis, so they are not asymptotically stable there and the linearisation cannot decide their \
             stability (ẇ = eʷ − 1 − w has the eigenvalue 0 and is unstable)",
            if on_axis.len() == 1 { "" } else { "s" },
            fmt_eigs(&on_axis)
        )
    } else {
        return Some(eigs);
    };
    cx.error_at(
        span,
        format!(
            "the model {which}; choose other outputs, or accept it with `allow_non_minimum_phase = true`"
        ),
    );
    None
}

fn fmt_list(v: &[usize]) -> String {
    if v.len() == 1 {
        v[0].to_string()
    } else {
        format!(
            "[{}]",
            v.iter()
                .map(|r| r.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

/// Eigenvalues as text, a conjugate pair once as `re ± im·i`.
pub fn fmt_eigs(e: &[&(f64, f64)]) -> String {
    e.iter()
        .filter(|(_, im)| *im >= -1e-12)
        .map(|(re, im)| {
            if im.abs() < 1e-12 {
                format!("{}", round(*re))
            } else {
                format!("{} ± {}i", round(*re), round(im.abs()))
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn round(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// Evaluates expressions with the given names; unknown names are reported.
fn eval_all(gr: &Graph, es: &[ExprId], env: &[(String, f64)]) -> Result<Vec<f64>, String> {
    let lookup = |name: &str| env.iter().find(|(k, _)| k == name).map(|(_, v)| *v);
    gr.eval_many(es, &lookup).map_err(|e| match e {
        crate::expr::EvalError::UnknownVariable(v) => format!(
            "they depend on the parameter `{v}`, which has no nominal value; give one with `parameters = [{v} = …]`"
        ),
        other => format!("the model is not finite at the operating point ({other})"),
    })
}

/// Eigenvalues of the linearised zero dynamics at x*: the closed loop ẋ = f + g·A⁻¹(−b) (v = 0),
/// linearised exactly, restricted to the kernel of ∂z/∂x (an invariant subspace at an
/// equilibrium).
fn zero_dynamics_eigs(
    model: &mut Model,
    chains: &[OutputChain],
    env: &[(String, f64)],
) -> Result<Vec<(f64, f64)>, String> {
    let n = model.states.len();
    let m = model.inputs.len();
    let gr = &mut model.graph;
    let a: Vec<Vec<ExprId>> = chains.iter().map(|c| c.decoupling_row.clone()).collect();
    if m > 4 {
        return Err("more than 4 inputs".into());
    }
    let (ainv, _) = inverse(gr, &a);
    let b: Vec<ExprId> = chains.iter().map(|c| c.lie[c.r]).collect();
    // u = −A⁻¹ b
    let mut u = Vec::with_capacity(m);
    for row in &ainv {
        let mut acc = gr.constant(0.0);
        for (j, &bj) in b.iter().enumerate() {
            let t = gr.mul(row[j], bj);
            acc = gr.sub(acc, t);
        }
        u.push(gr.simplify(acc));
    }
    let mut closed = Vec::with_capacity(n);
    for i in 0..n {
        let mut acc = model.f[i];
        for (j, &uj) in u.iter().enumerate() {
            let t = gr.mul(model.g[j][i], uj);
            acc = gr.add(acc, t);
        }
        closed.push(gr.simplify(acc));
    }
    let at_op = eval_all(gr, &closed, env)?;
    let scale = 1.0 + at_op.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if at_op.iter().any(|v| v.abs() > 1e-9 * scale) {
        return Err(format!(
            "the operating point is not an equilibrium of the loop holding the outputs (ẋ = [{}] there); declare \
             an equilibrium as `operating_point`",
            at_op
                .iter()
                .map(|v| format!("{}", round(*v)))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let jac = gr.jacobian(&closed, &model.states);
    let flat: Vec<ExprId> = jac.iter().flatten().copied().collect();
    let jv = eval_all(gr, &flat, env)?;
    let z: Vec<ExprId> = chains
        .iter()
        .flat_map(|c| c.lie[..c.r].iter().copied())
        .collect();
    let dz = gr.jacobian(&z, &model.states);
    let flat: Vec<ExprId> = dz.iter().flatten().copied().collect();
    let dzv = eval_all(gr, &flat, env)?;
    let j = DMatrix::from_row_slice(n, n, &jv);
    let dz = DMatrix::from_row_slice(z.len(), n, &dzv);
    let gram = dz.transpose() * &dz;
    let eig = gram.symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let k = n - z.len();
    let w = DMatrix::from_fn(n, k, |i, c| eig.eigenvectors[(i, order[c])]);
    let zd = w.transpose() * j * &w;
    let ev = zd.complex_eigenvalues();
    Ok(ev.iter().map(|c| (c.re, c.im)).collect())
}

/// Sample points around x* at which involutivity is checked besides x* itself.
const NEIGHBOURS: usize = 6;

/// Numerical rank of the columns `cols` (each scaled to unit length first, so that the
/// magnitudes of ad_f^k g do not matter): singular values above 1e-8 of the largest.
fn column_rank(cols: &[Vec<f64>], n: usize) -> usize {
    let big = cols
        .iter()
        .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    if cols.is_empty() || big == 0.0 {
        return 0;
    }
    let mut data = Vec::with_capacity(n * cols.len());
    for c in cols {
        let norm = c.iter().map(|v| v * v).sum::<f64>().sqrt();
        let s = if norm > 1e-12 * big { 1.0 / norm } else { 0.0 };
        data.extend(c.iter().map(|v| v * s));
    }
    let m = DMatrix::from_column_slice(n, cols.len(), &data);
    let sv = m.singular_values();
    let top = sv.iter().copied().fold(0.0, f64::max);
    sv.iter().filter(|&&s| s > 1e-8 * top).count()
}

/// Rank of [g, ad_f g, …, ad_f^(n−1) g] at x*, and involutivity of span{g, …, ad_f^(n−2) g}
/// on a neighbourhood of x*: the rank of the span and of the span with all its brackets
/// [ad_f^i g, ad_f^j g] are compared at x* and at [`NEIGHBOURS`] pseudo-random points around
/// it (radius 0.05·max(1, |x*ᵢ|)); the distribution must also keep its rank there (a rank that
/// drops at x* is not a regular distribution). The brackets come from the Taylor expansion of
/// the flow ([`Graph::ad_powers`]), in time polynomial in n.
#[allow(clippy::needless_range_loop)] // index pairs (i, j) of brackets
fn state_linearizability(model: &mut Model, env: &[(String, f64)]) -> Option<Linearizability> {
    let n = model.states.len();
    let gr = &mut model.graph;
    let jac = gr.jacobian(&model.f, &model.states);
    let g = model.g[0].clone();
    let lookup = |name: &str| env.iter().find(|(k, _)| k == name).map(|(_, v)| *v);
    let x_star: Vec<f64> = model
        .states
        .iter()
        .map(|s| lookup(s))
        .collect::<Option<_>>()?;
    let gr: &Graph = gr;
    let ad = |x: &[f64], dir: &[f64]| {
        gr.ad_powers(&model.f, &jac, &g, &model.states, &lookup, x, dir, n - 1)
            .ok()
    };
    let zero = vec![0.0; n];
    let at_star = ad(&x_star, &zero)?;
    let rank = column_rank(&at_star.value, n);
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut points = vec![x_star.clone()];
    for _ in 0..NEIGHBOURS {
        points.push(
            x_star
                .iter()
                .map(|&c| {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    let u = (rng >> 11) as f64 / (1u64 << 53) as f64;
                    c + 0.05 * c.abs().max(1.0) * (2.0 * u - 1.0)
                })
                .collect(),
        );
    }
    let span = n - 1;
    let mut involutive = true;
    let mut base_rank_star = None;
    for p in &points {
        let base = ad(p, &zero)?;
        let cols: Vec<Vec<f64>> = base.value[..span].to_vec();
        let base_rank = column_rank(&cols, n);
        let star_rank = *base_rank_star.get_or_insert(base_rank);
        // D(ad_f^j g)·ad_f^i g for every i < n − 1, all j at once per i.
        let along: Vec<Vec<Vec<f64>>> = (0..span)
            .map(|i| ad(p, &base.value[i]).map(|a| a.along))
            .collect::<Option<_>>()?;
        let mut all = cols.clone();
        for i in 0..span {
            for j in i + 1..span {
                all.push((0..n).map(|c| along[i][j][c] - along[j][i][c]).collect());
            }
        }
        if column_rank(&all, n) != base_rank || base_rank != star_rank {
            involutive = false;
            break;
        }
    }
    Some(Linearizability { rank, involutive })
}
