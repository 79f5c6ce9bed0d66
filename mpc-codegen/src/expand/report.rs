//! `mpc-codegen report`: the [`ItemReport`] of an annotated item, filled from the very analysis
//! and synthesis the macros run (the same calls as [`super::expand_model`] and
//! [`super::linear_mpc::expand_struct`]), so the report shows what the compiler built. Nothing is
//! re-derived here: the Lie derivatives, relative degrees and decoupling rows are those of
//! `analyse::lie` ((2.166)–(2.172)), the MPC matrices those of `synth::mpc` ((2.131)–(2.136)).
//! Only the symbolic control law u = A(x)⁻¹(v − b(x)), which the emitted code solves numerically,
//! is formed here from the analysis' A(x) and b(x) (by cofactors, `analyse::lie::inverse`).

use crate::analyse::lie::{self, Analysis};
use crate::emit::mpc::{self as emit_mpc, ModelSource};
use crate::emit::report::{
    Formula, ItemReport, Linearizability, ModelReport, MpcReport, OutputReport, PrunedRow,
    PruningReport,
};
use crate::expr::{ExprId, Graph};
use crate::parse::attr::Matrix;
use crate::parse::ctxt::Ctxt;
use crate::parse::model::{self, ModelDecl};
use crate::parse::mpc::{DeclModel, MpcDecl, Terminal};
use crate::synth::feedback::{self, OuterGains};
use crate::synth::mpc::MpcSynth;
use mpc_runtime::condense::Indexing;
use proc_macro2::{Span, TokenStream};

/// Largest formula the report prints, in operations as a tree (every use of a shared subterm
/// counted): about a megabyte of text. Deep derivative chains exceed it by far (L_f^10 h of the
/// chain in `tests/feedback_deep_chain.rs`: 7·10⁸), and are named with their size instead.
pub const MAX_REPORT_OPS: usize = 100_000;

fn formula(gr: &Graph, e: ExprId) -> Formula {
    let ops = gr.count_ops(e);
    if ops > MAX_REPORT_OPS {
        let s = format!(
            "… ({ops} operations as a tree, {} with shared subterms once: beyond the report's {MAX_REPORT_OPS})",
            gr.count_dag_ops(&[e])
        );
        return Formula {
            math: s.clone(),
            latex: format!("\\text{{{s}}}"),
        };
    }
    Formula {
        math: gr.to_math(e),
        latex: gr.to_latex(e),
    }
}

fn bug(span: Span, what: &str) -> syn::Error {
    syn::Error::new(span, format!("mpc-codegen bug: {what}"))
}

/// The report of a `#[control_affine]` struct (with its stacked `#[linear_mpc]`, if any):
/// `attr` are the attribute's arguments, `item` the struct without that attribute. Errors are
/// the compiler's, spanned on the user's tokens.
pub fn control_affine(attr: TokenStream, item: TokenStream) -> syn::Result<ItemReport> {
    let item: syn::ItemStruct = syn::parse2(item)?;
    let cx = Ctxt::new();
    let decl = model::parse(&cx, attr, &item);
    cx.check()?;
    let decl = decl.ok_or_else(|| bug(item.ident.span(), "declaration not read"))?;
    let mut an = lie::analyse(&decl)?;
    let outer = feedback::outer_gains(&decl, &an)?;
    let model = model_report(&decl, &mut an, outer.as_ref());
    let nf_mpc = super::normal_form_mpc::report(&decl, &an)?;
    let nmpc = super::nonlinear_mpc::report(&decl, &mut an)?;
    let mpc = match &decl.stacked_mpc {
        Some(attr) => {
            let (args, source) = super::control_affine::stacked_source(&decl, &mut an, attr)?;
            if matches!(source, ModelSource::Linearized { .. }) {
                // Parameter-dependent tables exist only once the controller is constructed.
                return Ok(ItemReport {
                    name: decl.item.ident.to_string(),
                    states: an.model.states.clone(),
                    inputs: an.model.inputs.clone(),
                    params: an.model.params.clone(),
                    model: Some(ModelReport {
                        notes: {
                            let mut n = model.notes;
                            n.push("The stacked MPC's tables depend on the struct-field parameters: they are computed when the controller is constructed (`new(&model)`), so the report shows none.".into());
                            n
                        },
                        ..model
                    }),
                    mpc: None,
                    nf_mpc,
                    nmpc,
                });
            }
            let cx = Ctxt::new();
            let s = emit_mpc::synthesize_with_model(&cx, args, &decl.item, &source);
            cx.check()?;
            let s = s.ok_or_else(|| bug(decl.span, "stacked MPC not synthesised"))?;
            Some(mpc_report(&s.decl, &s.synth, &source))
        }
        None => None,
    };
    Ok(ItemReport {
        name: decl.item.ident.to_string(),
        states: an.model.states.clone(),
        inputs: an.model.inputs.clone(),
        params: an.model.params.clone(),
        model: Some(model),
        mpc,
        nf_mpc,
        nmpc,
    })
}

/// The report of a `#[linear_mpc]` struct whose model is written in the attribute.
pub fn linear_mpc(attr: TokenStream, item: TokenStream) -> syn::Result<ItemReport> {
    let item: syn::ItemStruct = syn::parse2(item)?;
    let cx = Ctxt::new();
    let decl = super::linear_mpc::declaration(&cx, attr, &item);
    let synth = decl
        .as_ref()
        .and_then(|d| emit_mpc::synthesize_declared(&cx, d));
    cx.check()?;
    let (decl, synth) = decl
        .zip(synth)
        .ok_or_else(|| bug(item.ident.span(), "linear_mpc not synthesised"))?;
    let (source, _) =
        emit_mpc::declared_source(&decl).ok_or_else(|| bug(decl.span, "no declared model"))?;
    Ok(ItemReport {
        name: item.ident.to_string(),
        states: synth.names.states.clone(),
        inputs: synth.names.inputs.clone(),
        params: vec![],
        model: None,
        mpc: Some(mpc_report(&decl, &synth, &source)),
        nf_mpc: None,
        nmpc: None,
    })
}

/// Names for the virtual inputs v that clash with no state, input or parameter.
fn virtual_inputs(model: &lie::Model, p: usize) -> Vec<String> {
    let taken = |s: &str| {
        model
            .states
            .iter()
            .chain(&model.inputs)
            .chain(&model.params)
            .any(|n| n == s)
    };
    for base in ["v", "w", "nu", "vv"] {
        let names: Vec<String> = if p == 1 {
            vec![base.to_string()]
        } else {
            (1..=p).map(|i| format!("{base}{i}")).collect()
        };
        if !names.iter().any(|n| taken(n)) {
            return names;
        }
    }
    (1..=p).map(|i| format!("__v{i}")).collect()
}

/// `a + b` as text, `a - b'` when `b` opens with a minus (that minus binds its first term only).
fn join_sum(a: &str, b: &str) -> String {
    match (a, b) {
        ("0", _) => b.to_string(),
        (_, "0") => a.to_string(),
        _ => match b.strip_prefix('-') {
            Some(rest) => format!("{a} - {rest}"),
            None => format!("{a} + {b}"),
        },
    }
}

/// A number as people write it: rounded to 9 significant decimals (`-1`, not `-0.9999999999999998`).
fn num(v: f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

fn model_report(decl: &ModelDecl, an: &mut Analysis, outer: Option<&OuterGains>) -> ModelReport {
    let n = an.model.states.len();
    let p = an.chains.len();
    let mut notes = Vec::new();
    let gr = &an.model.graph;
    let outputs: Vec<OutputReport> = an
        .chains
        .iter()
        .map(|c| OutputReport {
            expr: formula(gr, c.lie[0]),
            relative_degree: c.r,
            lie_derivatives: c.lie[..c.r].iter().map(|e| formula(gr, *e)).collect(),
            lie_f_r: formula(gr, c.lie[c.r]),
            decoupling_row: c.decoupling_row.iter().map(|e| formula(gr, *e)).collect(),
        })
        .collect();
    let f = an.model.f.iter().map(|e| formula(gr, *e)).collect();
    let g = an
        .model
        .g
        .iter()
        .map(|col| col.iter().map(|e| formula(gr, *e)).collect())
        .collect();

    // The law, symbolically: u = A(x)⁻¹(v − b(x)); for the mechanical form the emitted (2.158).
    let vs = virtual_inputs(&an.model, p);
    let control_law = control_law(an, &vs, &mut notes);
    let decoupling_det = an.det.map(|d| formula(&an.model.graph, d));
    analysis_notes(decl, an, outer, &mut notes);
    let linearizability = an.linearizability.as_ref().map(|l| Linearizability {
        controllability_rank: l.rank,
        involutive: l.involutive,
        state_linearizable: l.rank == n && l.involutive,
    });
    ModelReport {
        f,
        g,
        outputs,
        zero_dynamics_dim: an.zero_dynamics,
        decoupling_det,
        control_law,
        virtual_inputs: vs,
        linearizability,
        notes,
    }
}

/// The control law as formulas: (2.158) for the mechanical form, u = −A⁻¹b + A⁻¹v written
/// as the seed does for up to 4 inputs, else a note that it is solved numerically.
fn control_law(an: &mut Analysis, vs: &[String], notes: &mut Vec<String>) -> Vec<Formula> {
    let m = an.model.inputs.len();
    let p = an.chains.len();
    let model = &mut an.model;
    let gr = &mut model.graph;
    let v: Vec<ExprId> = vs.iter().map(|s| gr.var(s)).collect();
    let mut control_law = Vec::new();
    let mut law_parts = Vec::new();
    if let Some(mech) = &model.mechanical {
        // τ = M(q)·v + C(q, q̇)·q̇ + g(q) (2.158), v = q̈ the virtual input.
        for i in 0..m {
            let mut acc = mech.gravity[i];
            for (j, vj) in v.iter().enumerate().take(m) {
                let t = gr.mul(mech.mass[i][j], *vj);
                acc = gr.add(acc, t);
                let qd = gr.var(&mech.velocity[j]);
                let t = gr.mul(mech.coriolis[i][j], qd);
                acc = gr.add(acc, t);
            }
            control_law.push(gr.simplify(acc));
        }
        notes.push(format!(
            "mechanical form: the law is (2.158) τ = M(q)·{0} + C(q, q̇)·q̇ + g(q) with {0} = q̈ the virtual input; M is never inverted",
            if vs.len() == 1 { vs[0].clone() } else { format!("({})", vs.join(", ")) }
        ));
    } else if p == m && m <= 4 {
        // Written as the seed does, the state feedback first: u = −A⁻¹b + A⁻¹v.
        let a: Vec<Vec<ExprId>> = an.chains.iter().map(|c| c.decoupling_row.clone()).collect();
        let (ainv, _) = lie::inverse(gr, &a);
        for row in &ainv {
            let mut fb = gr.constant(0.0);
            let mut fv = gr.constant(0.0);
            for (i, c) in an.chains.iter().enumerate() {
                let t = gr.mul(row[i], c.lie[c.r]);
                fb = gr.sub(fb, t);
                let t = gr.mul(row[i], v[i]);
                fv = gr.add(fv, t);
            }
            let (fb, fv) = (gr.simplify(fb), gr.simplify(fv));
            law_parts.push((fb, fv));
            let sum = gr.add(fb, fv);
            control_law.push(gr.simplify(sum));
        }
    } else {
        notes.push(format!(
            "the law u = A(x)⁻¹(v − b(x)) is solved numerically at run time ({m} inputs, {p} outputs)"
        ));
    }
    let gr = &an.model.graph;
    if law_parts.is_empty() {
        control_law.iter().map(|e| formula(gr, *e)).collect()
    } else {
        law_parts
            .iter()
            .map(|(fb, fv)| {
                let (b, v) = (formula(gr, *fb), formula(gr, *fv));
                Formula {
                    math: join_sum(&b.math, &v.math),
                    latex: join_sum(&b.latex, &v.latex),
                }
            })
            .collect()
    }
}

/// The notes on the checks: the operating point, the zero dynamics, the outer loop's gains.
fn analysis_notes(
    decl: &ModelDecl,
    an: &Analysis,
    outer: Option<&OuterGains>,
    notes: &mut Vec<String>,
) {
    if let Some(jet) = &an.jet {
        let roots: Vec<_> = an
            .chains
            .iter()
            .flat_map(|c| c.lie.iter().copied())
            .collect();
        notes.push(format!(
            "z = Φ(x) and b(x) are emitted in Taylor mode (`derivatives = taylor`, or `auto` above {} operations): \
             a program of {} operations on {} slots run once per order k = 0 … {}, where the symbolic derivatives \
             take {} operations",
            crate::analyse::lie::TAYLOR_ABOVE,
            jet.len(),
            jet.slots,
            an.chains.iter().map(|c| c.r).max().unwrap_or(0),
            an.model.graph.count_dag_ops(&roots)
        ));
    }
    notes.push(format!(
        "checks at the operating point x* = {:?} (declared: {})",
        an.x_op,
        if decl.operating_point.is_some() {
            "yes"
        } else {
            "no, the origin"
        }
    ));
    let nz: usize = an.chains.iter().map(|c| c.r).sum();
    if an.zero_dynamics == 0 {
        notes.push(format!(
            "Σr = {nz} = n: no zero dynamics, the closed loop is exactly linear in z"
        ));
    } else {
        match &an.zero_dynamics_eigenvalues {
            Some(e) => notes.push(format!(
                "{} states of zero dynamics; linearised at x* their eigenvalues are {}",
                an.zero_dynamics,
                e.iter()
                    // A conjugate pair once, as re ± im·i.
                    .filter(|(_, im)| *im >= -1e-12)
                    .map(|(re, im)| if im.abs() < 1e-12 {
                        format!("{re:.6}")
                    } else {
                        format!("{re:.6} ± {:.6}i", im.abs())
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            None => notes.push(format!(
                "{} states of zero dynamics, stability not checked (`allow_non_minimum_phase = true`)",
                an.zero_dynamics
            )),
        }
    }
    if let Some(o) = outer {
        for (i, (k, ps)) in o.gains.iter().zip(&o.poles).enumerate() {
            let ki = o
                .integral
                .as_ref()
                .map(|ki| {
                    format!(
                        ", integral action k_I = {} on ξ = ∫(y − y_ref) dt",
                        num(ki[i])
                    )
                })
                .unwrap_or_default();
            notes.push(format!(
                "outer loop of y{}: gains k = [{}]{ki}, error poles {}",
                i + 1,
                k.iter().map(|v| num(*v)).collect::<Vec<_>>().join(", "),
                ps.iter()
                    .map(|(re, im)| if im.abs() < 1e-9 {
                        num(*re)
                    } else {
                        format!("{} ± {}i", num(*re), num(im.abs()))
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
}

fn rows(v: &[f64], r: usize, c: usize) -> Vec<Vec<f64>> {
    (0..r)
        .map(|i| {
            v.get(i * c..(i + 1) * c)
                .map_or_else(Vec::new, |s| s.to_vec())
        })
        .collect()
}

fn matrix_rows(m: &Matrix) -> Vec<Vec<f64>> {
    rows(&m.data, m.rows, m.cols)
}

fn declared<T>(v: &Option<crate::parse::mpc::Spanned<T>>) -> bool {
    v.is_some()
}

/// The constraint types active in the QP, one line each.
fn constraint_lines(decl: &MpcDecl, s: &MpcSynth) -> Vec<String> {
    let m = s.m;
    let mut constraints = Vec::new();
    if declared(&decl.u_min) || declared(&decl.u_max) {
        constraints.push(if s.bounds {
            format!(
                "input bounds u_min ≤ u(k) ≤ u_max (2.115): {} simple bounds on U",
                2 * m * s.horizon
            )
        } else {
            "input bounds u_min ≤ u(k) ≤ u_max (2.115): rows of W z ≤ v (2.118) (prestabilised, u = −Kx + v)".to_string()
        });
    }
    if declared(&decl.du_min) || declared(&decl.du_max) {
        constraints.push(
            "input-rate bounds du_min ≤ u(k) − u(k−1) ≤ du_max: rows of W z ≤ v (2.118)".into(),
        );
    }
    let soft = if s.ns > 0 {
        format!(", soft: {} slack variables with exact penalty", s.ns)
    } else {
        String::new()
    };
    if declared(&decl.x_min) || declared(&decl.x_max) {
        constraints.push(format!(
            "state bounds x_min ≤ x(k) ≤ x_max: rows of W z ≤ v (2.118){soft}"
        ));
    }
    if declared(&decl.y_min) || declared(&decl.y_max) {
        constraints.push(format!(
            "output bounds y_min ≤ Cx(k) ≤ y_max: rows of W z ≤ v (2.118){soft}"
        ));
    }
    if s.m_eq > 0 {
        constraints.push(format!(
            "terminal equality x(N) = x_r: {} rows of G z = q (2.117)",
            s.m_eq
        ));
    }
    if s.m_in > 0 {
        constraints.push(format!("{} inequality rows W z ≤ v in all", s.m_in));
    }
    constraints
}

fn mpc_report(decl: &MpcDecl, s: &MpcSynth, source: &ModelSource) -> MpcReport {
    let (n, m, nz, np) = (s.n, s.m, s.nz, s.np);
    let ts = match &decl.model {
        DeclModel::Continuous { ts, .. } => Some(ts.value),
        DeclModel::External { ts: Some(t) } => Some(t.value),
        _ => None,
    };
    let ts_text = ts.map(|t| format!("T_s = {t} s")).unwrap_or_default();
    let (source_text, a_c, b_c, op) = match source {
        ModelSource::Discrete { .. } => (
            "declared discrete model x(k+1) = Ax(k) + Bu(k) (2.112)".to_string(),
            None,
            None,
            None,
        ),
        ModelSource::Continuous { a_c, b_c, .. } => (
            format!(
                "zero-order hold at compile time of the declared continuous model ẋ = A_c x + B_c u, {ts_text}"
            ),
            Some(matrix_rows(a_c)),
            Some(matrix_rows(b_c)),
            None,
        ),
        ModelSource::ContinuousAt {
            a_c,
            b_c,
            x_op,
            u_op,
            ..
        } => (
            format!(
                "exact Jacobians of the `control_affine` model at x* = {x_op:?}, u* = {u_op:?} \
                 (A_c = ∂(f + g u)/∂x, B_c = g(x*)), then zero-order hold, {ts_text}; the controller \
                 works in deviations from (x*, u*), its API in absolute values"
            ),
            Some(matrix_rows(a_c)),
            Some(matrix_rows(b_c)),
            Some((x_op.clone(), u_op.clone())),
        ),
        ModelSource::Linearized { .. } => (
            "Jacobians of the `control_affine` model evaluated at run time".to_string(),
            None,
            None,
            None,
        ),
    };
    let indexing = match s.indexing {
        Some(Indexing::Seed) => {
            "the seed's J = Σ_{k=0}^{N−1} x(k)ᵀQx(k) + u(k)ᵀRu(k) (2.113), X = x(0..N−1) (2.127)"
        }
        _ => "J = Σ_{k=0}^{N−1} u(k)ᵀRu(k) + Σ_{k=1}^{N} x(k)ᵀQx(k), terminal weight on x(N)",
    }
    .to_string();
    let terminal = match &decl.terminal {
        Terminal::Riccati => "P from the discrete algebraic Riccati equation (LQR cost-to-go)",
        Terminal::None => "none",
        Terminal::Equality => "terminal equality x(N) = x_r (2.117)",
        Terminal::Given(_) => "P as declared",
    }
    .to_string();

    let constraints = constraint_lines(decl, s);

    let mut notes = vec![format!(
        "decision vector z: {nz} entries ({}{}); parameter vector p: {np} entries",
        if s.prestabilized {
            "V of u = −Kx + v, K the LQR gain"
        } else {
            "U = (u(0), …, u(N−1)) (2.129)"
        },
        if s.ns > 0 { ", then the slacks" } else { "" }
    )];
    match (&s.kalman, s.offset_free) {
        (Some(k), _) => notes.push(format!(
            "steady-state Kalman filter from y = Cx (`KALMAN_GAIN`, {}×{}{}): error dynamics A − LC with spectral radius {:.4}",
            k.ne,
            k.ny,
            if k.offset_free {
                ", estimating (x, d) of the offset-free model"
            } else {
                ""
            },
            k.rho
        )),
        (None, true) => {
            notes.push("offset-free tracking: disturbance observer on x(k+1) = Ax + Bu + e".into())
        }
        (None, false) => {}
    }
    if s.ny > 0 {
        notes.push(format!("{} outputs y = Cx", s.ny));
    }
    let fx: Vec<f64> = (0..nz)
        .flat_map(|i| s.f_p[i * np..i * np + n].to_vec())
        .collect();
    let bounds =
        crate::synth::names::bound_rows(decl, &s.names, op.as_ref().map(|(x, u)| (&x[..], &u[..])));
    let pruning = pruning_report(s, op.as_ref().map(|(x, _)| &x[..]));
    MpcReport {
        horizon: s.horizon,
        source: source_text,
        indexing,
        terminal,
        a: rows(&s.a, n, n),
        b: rows(&s.b, n, m),
        a_c,
        b_c,
        sample_time: ts,
        operating_point: op,
        h: rows(&s.h, nz, nz),
        f_x: rows(&fx, nz, n),
        cond_h: s.cond_h,
        constraints,
        notes,
        names: s.names.clone(),
        q: rows(&decl.q.value.data, n, n),
        r: rows(&decl.r.value.data, m, m),
        bounds,
        pruning,
    }
}

/// The pruned rows (`x0_min`, `x0_max`) with their proofs; `None` without a box. `op_x`: the
/// operating point's state, added back for the absolute box.
fn pruning_report(s: &MpcSynth, op_x: Option<&[f64]>) -> Option<PruningReport> {
    if s.x0_lo.is_empty() {
        return None;
    }
    let abs = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(j, x)| x + op_x.map_or(0.0, |o| o[j]))
            .collect()
    };
    let pruned = s
        .pruned
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.map(|slack| (i, slack)))
        .map(|(i, slack)| {
            let src = s.row_source.get(i).copied().unwrap_or(usize::MAX);
            PrunedRow {
                row: i,
                bound: bound_name(s, src),
                stage: s.row_source[..i].iter().filter(|&&r| r == src).count() + 1,
                slack,
            }
        })
        .collect();
    Some(PruningReport {
        x0_min: abs(&s.x0_lo),
        x0_max: abs(&s.x0_hi),
        rows: s.m_in,
        pruned,
    })
}

/// The bound entry `i` of the limits vector is, as `x_max[name]`.
fn bound_name(s: &MpcSynth, i: usize) -> String {
    use mpc_runtime::controller::limits::LimitKind;
    let lay = &s.limit_layout;
    let kinds = [
        (LimitKind::Input, "u", &s.names.inputs),
        (LimitKind::State, "x", &s.names.states),
        (LimitKind::Output, "y", &s.names.outputs),
        (LimitKind::Rate, "du", &s.names.inputs),
    ];
    for (kind, what, names) in kinds {
        let (at, len) = lay.block(kind);
        if (at..at + 2 * len).contains(&i) {
            let (side, j) = if i < at + len {
                ("max", i - at)
            } else {
                ("min", i - at - len)
            };
            let name = names.get(j).cloned().unwrap_or_else(|| j.to_string());
            return format!("{what}_{side}[{name}]");
        }
    }
    format!("row source {i}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    #[test]
    fn predator_prey_reads_like_the_seed() {
        let r = control_affine(
            quote!(
                state = [x1, x2],
                input = [u],
                f = [x1.powi(2) + x2, x1],
                g = [0.0, 1.0],
                output = [x1]
            ),
            quote!(
                pub struct PredatorPrey;
            ),
        )
        .unwrap();
        let m = r.model.as_ref().unwrap();
        let o = &m.outputs[0];
        assert_eq!(o.relative_degree, 2);
        assert_eq!(o.lie_derivatives[0].math, "x1");
        assert_eq!(o.lie_derivatives[1].math, "x1^2 + x2");
        assert_eq!(o.decoupling_row[0].math, "1");
        assert_eq!(m.zero_dynamics_dim, 0);
        // u = −2x1(x1² + x2) − x1 + v, checked by value (the printed order is the engine's).
        let mut gr = Graph::new();
        let law = gr.parse_math(&m.control_law[0].math, None).unwrap();
        let lfr = gr.parse_math(&o.lie_f_r.math, None).unwrap();
        for (x1, x2, v) in [(0.3, -1.2, 0.5), (-2.0, 0.7, -1.0)] {
            let env = |s: &str| match s {
                "x1" => Some(x1),
                "x2" => Some(x2),
                "v" => Some(v),
                _ => None,
            };
            let want = -2.0 * x1 * (x1 * x1 + x2) - x1 + v;
            assert!((gr.eval(law, &env).unwrap() - want).abs() < 1e-12);
            assert!((gr.eval(lfr, &env).unwrap() - (v - want)).abs() < 1e-12);
        }
        let l = m.linearizability.as_ref().unwrap();
        assert_eq!(l.controllability_rank, 2);
        assert!(l.state_linearizable);
    }

    /// The proof of each pruned row, recomputed here from the definition: the largest value
    /// of w·z over the input box against the least v over the state box (3 stages, |u| ≤ 1,
    /// x(0) ∈ [−1, 1] × [−0.2, 0.2], |x| ≤ (2, 0.5)): x(1) = Ax(0) + Bu(0) reaches at most
    /// (1 + 0.02 + 0.005, 0.2 + 0.1), so stage 1's four rows are pruned with slacks 2 − 1.025
    /// and 0.5 − 0.3, less the margin; stage 3's velocity reaches 0.5 and is kept.
    #[test]
    fn pruned_rows_and_their_proofs() {
        let r = linear_mpc(
            quote!(
                a = [[1.0, 0.1], [0.0, 1.0]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[0.1]],
                horizon = 3,
                u_min = [-1.0],
                u_max = [1.0],
                x_min = [-2.0, -0.5],
                x_max = [2.0, 0.5],
                x0_min = [-1.0, -0.2],
                x0_max = [1.0, 0.2],
                state_names = ["p", "v"]
            ),
            quote!(
                pub struct Di;
            ),
        )
        .unwrap();
        let pr = r.mpc.as_ref().unwrap().pruning.clone().unwrap();
        assert_eq!((pr.rows, pr.x0_min.clone()), (12, vec![-1.0, -0.2]));
        let first: Vec<_> = pr
            .pruned
            .iter()
            .take(4)
            .map(|r| (r.row, r.bound.as_str(), r.stage))
            .collect();
        assert_eq!(
            first,
            [
                (0, "x_max[p]", 1),
                (1, "x_min[p]", 1),
                (2, "x_max[v]", 1),
                (3, "x_min[v]", 1)
            ]
        );
        let margin = |scale: f64| 1e-4 * scale;
        assert!(
            (pr.pruned[0].slack
                - (2.0 - 1.02 - 0.005 - margin(1.0 + 2.0 + 0.005 * 2.0 + 1.0 + 0.02)))
            .abs()
                < 1e-9
        );
        assert!(
            (pr.pruned[2].slack - (0.5 - 0.3 - margin(1.0 + 0.5 + 0.2 + 0.1 * 2.0))).abs() < 1e-9
        );
        assert!(
            pr.pruned.iter().all(|r| r.row != 10 && r.row != 11),
            "stage 3's velocity"
        );
        let json = crate::emit::report::render(&[r], crate::emit::report::Format::Json);
        assert!(
            json.contains("\"pruning\"") && json.contains("x_max[p]"),
            "{json}"
        );
    }

    #[test]
    fn double_integrator_mpc_matrices() {
        let r = linear_mpc(
            quote!(
                a = [[1.0, 0.1], [0.0, 1.0]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[0.1]],
                horizon = 3,
                u_min = [-1.0],
                u_max = [1.0]
            ),
            quote!(
                pub struct Di;
            ),
        )
        .unwrap();
        let p = r.mpc.unwrap();
        assert_eq!(p.horizon, 3);
        assert_eq!(p.a, vec![vec![1.0, 0.1], vec![0.0, 1.0]]);
        assert_eq!(p.h.len(), 3);
        assert_eq!(p.f_x.len(), 3);
        assert_eq!(p.f_x[0].len(), 2);
        // H symmetric positive definite; cond(H) ≥ 1.
        for i in 0..3 {
            for j in 0..3 {
                assert!((p.h[i][j] - p.h[j][i]).abs() < 1e-12);
            }
        }
        assert!(p.cond_h >= 1.0 && p.cond_h.is_finite());
        assert!(
            p.constraints[0].contains("input bounds"),
            "{:?}",
            p.constraints
        );
    }

    #[test]
    fn errors_are_the_compilers() {
        let e = linear_mpc(
            quote!(
                a = [[1.0, 0.1]],
                b = [[0.005], [0.1]],
                q = diag(1.0, 0.5),
                r = [[0.1]],
                horizon = 3
            ),
            quote!(
                pub struct Di;
            ),
        )
        .unwrap_err();
        assert!(e.to_string().contains("must be square"), "{e}");
    }
}
