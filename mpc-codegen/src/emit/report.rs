//! Reports of what the compiler derived, for people (Markdown), papers (LaTeX) and tools (JSON).
//!
//! The analysis stages fill an [`ItemReport`] per annotated item; this module only renders it.
//! The JSON shape is a stable contract (issue 5):
//! `{"items": [{"name", "states", "inputs", "params", "outputs": [{"expr", "relative_degree",
//! "lie_derivatives", "lie_f_r", "decoupling_row"}], "mpc": {"horizon", "A", "B", "H", "F_x"}}]}`,
//! with expressions in plain math syntax that SymPy reads; further keys are additions.

use serde_json::{Map, Value, json};

/// One expression in the two printed forms.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Formula {
    /// Plain math, SymPy-readable (`2*x1*(x1^2 + x2) + x1`).
    pub math: String,
    /// LaTeX.
    pub latex: String,
}

/// What was derived for one output y_i = h_i(x) ((2.165)–(2.172)).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OutputReport {
    /// h_i(x).
    pub expr: Formula,
    /// The relative degree r_i: the first derivative of y_i in which an input appears.
    pub relative_degree: usize,
    /// L_f^k h_i for k = 0 .. r_i − 1 (the normal-form coordinates of this output (2.171)).
    pub lie_derivatives: Vec<Formula>,
    /// L_f^(r_i) h_i: the drift part of y_i^(r_i).
    pub lie_f_r: Formula,
    /// L_gj L_f^(r_i − 1) h_i for each input j: the row of the decoupling matrix.
    pub decoupling_row: Vec<Formula>,
}

/// The single-input exact state-linearisability test at the operating point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Linearizability {
    /// Rank of [g, ad_f g, …, ad_f^(n−1) g] at the operating point.
    pub controllability_rank: usize,
    /// Whether span{g, …, ad_f^(n−2) g} is involutive there.
    pub involutive: bool,
    /// Both conditions: an output of relative degree n exists.
    pub state_linearizable: bool,
}

/// What was derived for a `control_affine` model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelReport {
    /// f(x), one entry per state.
    pub f: Vec<Formula>,
    /// g(x), one column per input, each with one entry per state.
    pub g: Vec<Vec<Formula>>,
    /// One entry per output.
    pub outputs: Vec<OutputReport>,
    /// n − Σ r_i.
    pub zero_dynamics_dim: usize,
    /// det A(x) of the decoupling matrix (when computed: square, up to 4 inputs).
    pub decoupling_det: Option<Formula>,
    /// The linearising law u = A(x)⁻¹(v − b(x)), one entry per input, in the original coordinates
    /// (empty when it is only solved numerically).
    pub control_law: Vec<Formula>,
    /// The names of the virtual inputs v in `control_law` (`v`, or `v1`, `v2`, …; another letter
    /// when those are taken by the model).
    pub virtual_inputs: Vec<String>,
    /// Present for single-input models.
    pub linearizability: Option<Linearizability>,
    /// Remarks (e.g. "2 zero dynamics remain").
    pub notes: Vec<String>,
}

/// What was computed for a `linear_mpc` controller ((2.127)–(2.136)).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MpcReport {
    /// The horizon N.
    pub horizon: usize,
    /// Where (A, B) came from (discrete, ZOH of a continuous model, linearisation).
    pub source: String,
    /// Which stage costs are summed: the seed's x(0..N−1) or x(1..N) with a terminal weight.
    pub indexing: String,
    /// The terminal weight used.
    pub terminal: String,
    /// A (2.112).
    pub a: Vec<Vec<f64>>,
    /// The continuous A_c that A was discretised from, if any.
    pub a_c: Option<Vec<Vec<f64>>>,
    /// The continuous B_c, if any.
    pub b_c: Option<Vec<Vec<f64>>>,
    /// The sample time of the discretisation, if any.
    pub sample_time: Option<f64>,
    /// The operating point (x*, u*) of a linearised model.
    pub operating_point: Option<(Vec<f64>, Vec<f64>)>,
    /// B (2.112).
    pub b: Vec<Vec<f64>>,
    /// H = 2(B̄ᵀQ̄B̄ + R̄) (2.135).
    pub h: Vec<Vec<f64>>,
    /// F = F_x x0 (2.136).
    pub f_x: Vec<Vec<f64>>,
    /// Condition number of H.
    pub cond_h: f64,
    /// The constraint types that are active in the QP.
    pub constraints: Vec<String>,
    /// Remarks (decision-vector layout, prestabilisation, offset-free tracking).
    pub notes: Vec<String>,
    /// The names of the states, inputs and outputs (`state_names`, … or `x1`, `u1`, `y1`, …).
    pub names: crate::synth::names::Names,
    /// The state weight Q (2.111).
    pub q: Vec<Vec<f64>>,
    /// The input weight R (2.111).
    pub r: Vec<Vec<f64>>,
    /// The declared bounds, absolute.
    pub bounds: Vec<crate::synth::names::BoundRow>,
    /// The rows pruned for the declared box of states x(0), with their proofs.
    pub pruning: Option<PruningReport>,
}

/// `x0_min`/`x0_max`: the box and the rows of W z ≤ v proved never active for x(0) in it
/// (`mpc_runtime::controller::prune`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PruningReport {
    /// The box's lower corner (absolute).
    pub x0_min: Vec<f64>,
    /// Its upper corner.
    pub x0_max: Vec<f64>,
    /// Rows of W z ≤ v in all.
    pub rows: usize,
    /// The pruned rows.
    pub pruned: Vec<PrunedRow>,
}

/// One pruned row and its proof: the bound it is, and by how much the largest value the simple
/// bounds allow it over the box stays below its right-hand side (after the margin).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PrunedRow {
    /// Index of the row in W z ≤ v.
    pub row: usize,
    /// The bound, e.g. `x_max[v]` (the bounded quantity's name).
    pub bound: String,
    /// Which of that bound's rows (1: the first predicted stage).
    pub stage: usize,
    /// v0 + inf v_p·p − sup w·z − margin, > 0.
    pub slack: f64,
}

/// Everything reported for one annotated item.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ItemReport {
    /// The struct's name.
    pub name: String,
    /// State names.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Parameter names (the struct's fields).
    pub params: Vec<String>,
    /// Present for `control_affine` models.
    pub model: Option<ModelReport>,
    /// Present for controllers.
    pub mpc: Option<MpcReport>,
    /// Present for a stacked `#[normal_form_mpc]`.
    pub nf_mpc: Option<NfMpcReport>,
    /// Present for a stacked `#[nonlinear_mpc]`.
    pub nmpc: Option<NmpcReport>,
}

/// The nonlinear MPC of a `#[nonlinear_mpc]` stacked under `#[control_affine]`: the NLP it
/// solves by SQP (real-time iterations), its weights and limits.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NmpcReport {
    /// Horizon N.
    pub horizon: usize,
    /// Sample time T_s.
    pub sample_time: f64,
    /// RK4 substeps M per sample.
    pub substeps: usize,
    /// diag Q.
    pub q: Vec<f64>,
    /// diag R.
    pub r: Vec<f64>,
    /// The terminal weight P (n × n) and how it was obtained.
    pub p: Vec<Vec<f64>>,
    /// See `p`.
    pub p_source: String,
    /// Input limits (±1e30: none).
    pub u_min: Vec<f64>,
    /// See `u_min`.
    pub u_max: Vec<f64>,
    /// State-bound rows of each stage: (state index, sign, signed bound): sign·x_i ≤ bound.
    pub state_bounds: Vec<(usize, f64, f64)>,
    /// Input-rate limits on u_k − u_{k−1} (±1e30: none).
    pub du_min: Vec<f64>,
    /// See `du_min`.
    pub du_max: Vec<f64>,
    /// Soft state bounds: (penalty ρ, slack weight w).
    pub soft: Option<(f64, f64)>,
    /// The description shared with the controller's rustdoc.
    pub description: Vec<String>,
}

/// The MPC on the exact normal form (2.171) of a `#[normal_form_mpc]` stacked under
/// `#[control_affine]`: its prediction model, the mapping of the limits, the later stages.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NfMpcReport {
    /// Horizon N.
    pub horizon: usize,
    /// Sample time T_s.
    pub sample_time: f64,
    /// Relative degrees r_i (the integrator chains).
    pub relative_degree: Vec<usize>,
    /// The exact discretisation of the chains: z(k+1) = A z(k) + B v(k).
    pub a: Vec<Vec<f64>>,
    /// See `a`.
    pub b: Vec<Vec<f64>>,
    /// Physical input limits (±1e30: none).
    pub u_min: Vec<f64>,
    /// See `u_min`.
    pub u_max: Vec<f64>,
    /// The default approximation of the later stages' limits (`frozen`, `predicted`).
    pub later_stages: String,
    /// cond(H) (estimate).
    pub cond_h: f64,
    /// The description shared with the controller's rustdoc (model, limits, later stages).
    pub description: Vec<String>,
}

/// The output format of a report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Markdown, for people.
    Markdown,
    /// LaTeX, for papers.
    Latex,
    /// JSON, for tools.
    Json,
}

impl Format {
    /// Parses `md`, `latex`, `json`.
    pub fn from_name(s: &str) -> Option<Format> {
        match s {
            "md" | "markdown" => Some(Format::Markdown),
            "latex" | "tex" => Some(Format::Latex),
            "json" => Some(Format::Json),
            _ => None,
        }
    }
}

/// Renders the reports of all items of one file.
pub fn render(items: &[ItemReport], format: Format) -> String {
    match format {
        Format::Json => {
            let v = json!({ "items": items.iter().map(item_json).collect::<Vec<_>>() });
            let mut s = serde_json::to_string_pretty(&v).unwrap_or_default();
            s.push('\n');
            s
        }
        Format::Markdown => items
            .iter()
            .map(item_markdown)
            .collect::<Vec<_>>()
            .join("\n"),
        Format::Latex => items.iter().map(item_latex).collect::<Vec<_>>().join("\n"),
    }
}

fn matrix_json(m: &[Vec<f64>]) -> Value {
    Value::Array(
        m.iter()
            .map(|r| Value::Array(r.iter().map(|v| finite_json(*v)).collect()))
            .collect(),
    )
}

fn finite_json(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

fn strings(v: &[String]) -> Value {
    Value::Array(v.iter().map(|s| Value::String(s.clone())).collect())
}

fn maths(v: &[Formula]) -> Value {
    Value::Array(v.iter().map(|f| Value::String(f.math.clone())).collect())
}

fn item_json(it: &ItemReport) -> Value {
    let mut o = Map::new();
    o.insert("name".into(), Value::String(it.name.clone()));
    o.insert("states".into(), strings(&it.states));
    o.insert("inputs".into(), strings(&it.inputs));
    o.insert("params".into(), strings(&it.params));
    if let Some(m) = &it.model {
        let outs: Vec<Value> = m
            .outputs
            .iter()
            .map(|out| {
                json!({
                    "expr": out.expr.math,
                    "relative_degree": out.relative_degree,
                    "lie_derivatives": maths(&out.lie_derivatives),
                    "lie_f_r": out.lie_f_r.math,
                    "decoupling_row": maths(&out.decoupling_row),
                })
            })
            .collect();
        o.insert("outputs".into(), Value::Array(outs));
        o.insert("f".into(), maths(&m.f));
        o.insert(
            "g".into(),
            Value::Array(m.g.iter().map(|c| maths(c)).collect()),
        );
        o.insert("zero_dynamics_dim".into(), json!(m.zero_dynamics_dim));
        if let Some(d) = &m.decoupling_det {
            o.insert("decoupling_det".into(), json!(d.math));
        }
        o.insert("control_law".into(), maths(&m.control_law));
        o.insert("virtual_inputs".into(), strings(&m.virtual_inputs));
        if let Some(l) = &m.linearizability {
            o.insert(
                "linearizability".into(),
                json!({
                    "controllability_rank": l.controllability_rank,
                    "involutive": l.involutive,
                    "state_linearizable": l.state_linearizable,
                }),
            );
        }
        o.insert("notes".into(), strings(&m.notes));
    }
    if let Some(p) = &it.mpc {
        let mut q = json!({
            "horizon": p.horizon,
            "source": p.source,
            "indexing": p.indexing,
            "terminal": p.terminal,
            "A": matrix_json(&p.a),
            "B": matrix_json(&p.b),
            "H": matrix_json(&p.h),
            "F_x": matrix_json(&p.f_x),
            "cond_H": finite_json(p.cond_h),
            "constraints": strings(&p.constraints),
            "notes": strings(&p.notes),
            "Q": matrix_json(&p.q),
            "R": matrix_json(&p.r),
            "state_names": strings(&p.names.states),
            "input_names": strings(&p.names.inputs),
            "output_names": strings(&p.names.outputs),
            "bounds": bounds_json(&p.bounds),
        });
        if let (Value::Object(q), Some(pr)) = (&mut q, &p.pruning) {
            q.insert("pruning".into(), pruning_json(pr));
        }
        if let Value::Object(q) = &mut q {
            if let Some(a_c) = &p.a_c {
                q.insert("A_c".into(), matrix_json(a_c));
            }
            if let Some(b_c) = &p.b_c {
                q.insert("B_c".into(), matrix_json(b_c));
            }
            if let Some(ts) = p.sample_time {
                q.insert("sample_time".into(), finite_json(ts));
            }
            if let Some((x, u)) = &p.operating_point {
                q.insert(
                    "x_op".into(),
                    matrix_json(std::slice::from_ref(x))[0].clone(),
                );
                q.insert(
                    "u_op".into(),
                    matrix_json(std::slice::from_ref(u))[0].clone(),
                );
            }
        }
        o.insert("mpc".into(), q);
    }
    if let Some(p) = &it.nf_mpc {
        o.insert("normal_form_mpc".into(), nf_json(p));
    }
    if let Some(p) = &it.nmpc {
        o.insert("nonlinear_mpc".into(), nmpc_json(p));
    }
    Value::Object(o)
}

/// The bounds as `[{"kind": "u", "name": "F", "min": -1.0, "max": null}, …]` (null: none).
fn bounds_json(rows: &[crate::synth::names::BoundRow]) -> Value {
    let side = |b: Option<f64>| b.map_or(Value::Null, finite_json);
    Value::Array(
        rows.iter()
            .map(
                |r| json!({"kind": r.kind, "name": r.name, "min": side(r.min), "max": side(r.max)}),
            )
            .collect(),
    )
}

/// `{"x0_min": […], "x0_max": […], "rows": m, "pruned": [{"row", "bound", "stage", "slack"}]}`.
fn pruning_json(p: &PruningReport) -> Value {
    let rows: Vec<Value> = p
        .pruned
        .iter()
        .map(|r| json!({"row": r.row, "bound": r.bound, "stage": r.stage, "slack": finite_json(r.slack)}))
        .collect();
    json!({
        "x0_min": matrix_json(std::slice::from_ref(&p.x0_min))[0].clone(),
        "x0_max": matrix_json(std::slice::from_ref(&p.x0_max))[0].clone(),
        "rows": p.rows,
        "pruned": rows,
    })
}

fn nmpc_json(p: &NmpcReport) -> Value {
    let lim = |v: &[f64]| Value::Array(v.iter().map(|&x| finite_json(x)).collect());
    let rows: Vec<Value> = p
        .state_bounds
        .iter()
        .map(|(i, sg, b)| json!({"state": i, "sign": finite_json(*sg), "bound": finite_json(*b)}))
        .collect();
    json!({
        "horizon": p.horizon,
        "sample_time": finite_json(p.sample_time),
        "substeps": p.substeps,
        "Q_diag": lim(&p.q),
        "R_diag": lim(&p.r),
        "P": matrix_json(&p.p),
        "P_source": p.p_source,
        "u_min": lim(&p.u_min),
        "u_max": lim(&p.u_max),
        "state_bounds": rows,
        "du_min": lim(&p.du_min),
        "du_max": lim(&p.du_max),
        "soft_bounds": p.soft.map(|(rho, w)| json!({"penalty": finite_json(rho), "weight": finite_json(w)})),
        "description": strings(&p.description),
    })
}

fn nf_json(p: &NfMpcReport) -> Value {
    let lim = |v: &[f64]| Value::Array(v.iter().map(|&x| finite_json(x)).collect());
    json!({
        "horizon": p.horizon,
        "sample_time": finite_json(p.sample_time),
        "relative_degree": p.relative_degree,
        "A": matrix_json(&p.a),
        "B": matrix_json(&p.b),
        "u_min": lim(&p.u_min),
        "u_max": lim(&p.u_max),
        "later_stages": p.later_stages,
        "cond_H": finite_json(p.cond_h),
        "description": strings(&p.description),
    })
}

/// `y`, `ẏ`, `ÿ`, `y^(3)`, … for the k-th derivative (`y2`, `ẏ2`, `ÿ2` for several outputs).
fn dot_name(base: &str, k: usize) -> String {
    let rest = base.strip_prefix('y').unwrap_or(base);
    match k {
        0 => base.to_string(),
        1 => format!("\u{1e8f}{rest}"),
        2 => format!("\u{ff}{rest}"),
        _ => format!("{base}^({k})"),
    }
}

fn output_name(i: usize, n: usize) -> String {
    if n == 1 {
        "y".into()
    } else {
        format!("y{}", i + 1)
    }
}

/// `L_f^r h + Σ_j (L_gj L_f^(r−1) h)·u_j`, omitting zero terms.
fn highest_derivative(out: &OutputReport, inputs: &[String], latex: bool) -> String {
    let pick = |f: &Formula| {
        if latex {
            f.latex.clone()
        } else {
            f.math.clone()
        }
    };
    let mut terms = Vec::new();
    if out.lie_f_r.math != "0" {
        terms.push(pick(&out.lie_f_r));
    }
    for (j, d) in out.decoupling_row.iter().enumerate() {
        let u = inputs
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("u{}", j + 1));
        match d.math.as_str() {
            "0" => {}
            "1" => terms.push(u),
            _ if latex => terms.push(format!("\\left({}\\right) {u}", d.latex)),
            _ => terms.push(format!("({})*{u}", d.math)),
        }
    }
    if terms.is_empty() {
        "0".into()
    } else {
        terms.join(" + ")
    }
}

/// The MPC's names and bounds as markdown list items.
fn mpc_names_markdown(p: &MpcReport) -> String {
    let mut s = format!(
        "- states: {}; inputs: {}\n",
        p.names.states.join(", "),
        p.names.inputs.join(", ")
    );
    if !p.names.outputs.is_empty() {
        s += &format!("- outputs y = Cx: {}\n", p.names.outputs.join(", "));
    }
    let side = |b: Option<f64>| b.map_or("none".to_string(), crate::emit::mpc::doc::num);
    for b in &p.bounds {
        s += &format!(
            "- bound on {} `{}`: min {}, max {}\n",
            b.kind,
            b.name,
            side(b.min),
            side(b.max)
        );
    }
    if let Some(pr) = &p.pruning {
        s += &pruning_markdown(pr);
    }
    s
}

/// The pruned rows as markdown list items, each with its proof's slack.
fn pruning_markdown(pr: &PruningReport) -> String {
    let num = crate::emit::mpc::doc::num;
    let corner = |v: &[f64]| v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ");
    let mut s = format!(
        "- box of states x(0) ∈ [({}), ({})]: {} of {} rows of W z ≤ v proved never active \
         (implied by the simple input bounds for every x(0) in the box), left out of the steps \
         whose state is in it\n",
        corner(&pr.x0_min),
        corner(&pr.x0_max),
        pr.pruned.len(),
        pr.rows
    );
    for r in &pr.pruned {
        s += &format!(
            "  - row {}: `{}` at stage {}, slack {} over the box\n",
            r.row,
            r.bound,
            r.stage,
            num(r.slack)
        );
    }
    s
}

/// The `## Condensed MPC` section.
fn mpc_markdown(p: &MpcReport) -> String {
    let mut s = String::new();
    s += &format!(
        "\n## Condensed MPC\n\n- horizon N = {}, n = {}, m = {}\n- (A, B): {}\n- cost: {}; terminal weight: {}\n- cond(H) = {:.6e}\n- constraints: {}\n",
        p.horizon,
        p.a.len(),
        p.b.first().map_or(0, |r| r.len()),
        p.source,
        p.indexing,
        p.terminal,
        p.cond_h,
        if p.constraints.is_empty() {
            "none".to_string()
        } else {
            p.constraints.join(", ")
        }
    );
    for n in &p.notes {
        s += &format!("- {n}\n");
    }
    s += &mpc_names_markdown(p);
    if let (Some(a_c), Some(b_c)) = (&p.a_c, &p.b_c) {
        s += &format!(
            "\nA_c =\n\n{}\nB_c =\n\n{}",
            matrix_text(a_c),
            matrix_text(b_c)
        );
    }
    s += &format!(
        "\nA =\n\n{}\nB =\n\n{}\nQ =\n\n{}\nR =\n\n{}",
        matrix_text(&p.a),
        matrix_text(&p.b),
        matrix_text(&p.q),
        matrix_text(&p.r)
    );
    if p.h.len() <= 12 {
        s += &format!(
            "\nH =\n\n{}\nF_x =\n\n{}",
            matrix_text(&p.h),
            matrix_text(&p.f_x)
        );
    } else {
        s += &format!(
            "\nH is {0}×{0} and F_x is {0}×{1} (see `--format json`).\n",
            p.h.len(),
            p.a.len()
        );
    }
    s
}

fn item_markdown(it: &ItemReport) -> String {
    let mut s = format!("# {}\n\n", it.name);
    s += &format!("- states: {}\n", it.states.join(", "));
    s += &format!("- inputs: {}\n", it.inputs.join(", "));
    if !it.params.is_empty() {
        s += &format!("- parameters: {}\n", it.params.join(", "));
    }
    if let Some(m) = &it.model {
        s += "\n## Dynamics ẋ = f(x) + g(x)u\n\n";
        for (i, (f, x)) in m.f.iter().zip(&it.states).enumerate() {
            let mut rhs = f.math.clone();
            for (j, col) in m.g.iter().enumerate() {
                if let Some(gij) = col.get(i)
                    && gij.math != "0"
                {
                    let u = it.inputs.get(j).cloned().unwrap_or_default();
                    rhs += &if gij.math == "1" {
                        format!(" + {u}")
                    } else {
                        format!(" + ({})*{u}", gij.math)
                    };
                }
            }
            s += &format!("    {}' = {rhs}\n", x);
        }
        s += "\n## Output derivatives (Lie derivatives along f, g)\n\n";
        let n_out = m.outputs.len();
        for (i, out) in m.outputs.iter().enumerate() {
            let y = output_name(i, n_out);
            for (k, l) in out.lie_derivatives.iter().enumerate() {
                s += &format!("    {} = {}\n", dot_name(&y, k), l.math);
            }
            s += &format!(
                "    {} = {}\n",
                dot_name(&y, out.relative_degree),
                highest_derivative(out, &it.inputs, false)
            );
            s += &format!("\n- relative degree of {y}: {}\n\n", out.relative_degree);
        }
        let z: Vec<String> = m
            .outputs
            .iter()
            .enumerate()
            .flat_map(|(i, o)| {
                (0..o.relative_degree).map(move |k| dot_name(&output_name(i, n_out), k))
            })
            .collect();
        s += &format!("- normal form (2.171): z = ({})\n", z.join(", "));
        s += &format!(
            "- decoupling matrix A(x) = [{}]\n",
            m.outputs
                .iter()
                .map(|o| format!(
                    "[{}]",
                    o.decoupling_row
                        .iter()
                        .map(|d| d.math.clone())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(d) = &m.decoupling_det {
            s += &format!("- det A(x) = {}\n", d.math);
        }
        s += &format!(
            "- zero dynamics: dimension {} (n − Σr)\n",
            m.zero_dynamics_dim
        );
        if let Some(l) = &m.linearizability {
            s += &format!(
                "- exact state linearisation: rank [g, ad_f g, …, ad_f^(n−1) g] = {} of {}, involutive: {}, linearisable: {}\n",
                l.controllability_rank,
                it.states.len(),
                if l.involutive { "yes" } else { "no" },
                if l.state_linearizable { "yes" } else { "no" }
            );
        }
        if !m.control_law.is_empty() {
            let v = match m.virtual_inputs.len() {
                1 => m.virtual_inputs[0].clone(),
                _ => format!("({})", m.virtual_inputs.join(", ")),
            };
            s += &format!("\n## Linearising law u = A(x)⁻¹({v} − b(x))\n\n");
            for (j, u) in m.control_law.iter().enumerate() {
                let name = it.inputs.get(j).cloned().unwrap_or_default();
                s += &format!("    {name} = {}\n", u.math);
            }
        }
        if !m.notes.is_empty() {
            s += "\n";
        }
        for n in &m.notes {
            s += &format!("- {n}\n");
        }
    }
    if let Some(p) = &it.mpc {
        s += &mpc_markdown(p);
    }
    if let Some(p) = &it.nf_mpc {
        s += &nf_markdown(p);
    }
    if let Some(p) = &it.nmpc {
        s += &nmpc_markdown(p);
    }
    s
}

/// The `## Nonlinear MPC` section.
fn nmpc_markdown(p: &NmpcReport) -> String {
    let mut s = format!(
        "\n## Nonlinear MPC (SQP, real-time iterations)\n\n- horizon N = {}, T_s = {} s, {} RK4 substeps per sample\n- Q = diag{:?}, R = diag{:?}, P: {}\n",
        p.horizon, p.sample_time, p.substeps, p.q, p.r, p.p_source
    );
    for (j, (lo, hi)) in p.u_min.iter().zip(&p.u_max).enumerate() {
        let side = |b: f64| {
            if b.abs() >= 1e30 {
                "none".to_string()
            } else {
                format!("{b}")
            }
        };
        s += &format!("- input {}: min {}, max {}\n", j + 1, side(*lo), side(*hi));
        let (dlo, dhi) = (
            p.du_min.get(j).copied().unwrap_or(-1e30),
            p.du_max.get(j).copied().unwrap_or(1e30),
        );
        if dlo.abs() < 1e30 || dhi.abs() < 1e30 {
            s += &format!(
                "- input {} rate u_k − u_(k−1): min {}, max {}\n",
                j + 1,
                side(dlo),
                side(dhi)
            );
        }
    }
    for (i, sg, b) in &p.state_bounds {
        s += &format!(
            "- state bound: {}x{} ≤ {b} at k = 1..N\n",
            if *sg < 0.0 { "−" } else { "" },
            i + 1
        );
    }
    if let Some((rho, w)) = p.soft {
        s += &format!("- state bounds soft: penalty ρ = {rho}, slack weight w = {w}\n");
    }
    s += "\n";
    for l in &p.description {
        s += &format!("{l}\n");
    }
    s += &format!("\nP =\n\n{}", matrix_text(&p.p));
    s
}

/// The `## MPC on the exact normal form` section.
fn nf_markdown(p: &NfMpcReport) -> String {
    let lim = |v: &[f64]| {
        let t: Vec<String> = v
            .iter()
            .map(|x| {
                if x.abs() >= 1e30 {
                    "none".into()
                } else {
                    format!("{x}")
                }
            })
            .collect();
        format!("[{}]", t.join(", "))
    };
    let r: Vec<String> = p.relative_degree.iter().map(|r| r.to_string()).collect();
    let mut s = format!(
        "\n## MPC on the exact normal form (2.171)\n\n- prediction model: chains of r = ({}) integrators, T_s = {} s, horizon N = {}\n- z(k+1) = A z(k) + B v(k), A = {}, B = {}\n- input limits on u = A(x)⁻¹(v − b(x)): u_min = {}, u_max = {} (stage 0 exact)\n- later stages: {}\n- cond(H) ≈ {:.6e}\n\n",
        r.join(", "),
        p.sample_time,
        p.horizon,
        matrix_text(&p.a),
        matrix_text(&p.b),
        lim(&p.u_min),
        lim(&p.u_max),
        p.later_stages,
        p.cond_h
    );
    for l in p.description.iter().filter(|l| !l.is_empty()) {
        s += &format!("{l}\n\n");
    }
    s
}

fn matrix_text(m: &[Vec<f64>]) -> String {
    m.iter()
        .map(|r| {
            let cells: Vec<String> = r.iter().map(|v| format!("{v:>12.6}")).collect();
            format!("    {}\n", cells.join(" "))
        })
        .collect()
}

fn latex_matrix(m: &[Vec<f64>]) -> String {
    let rows: Vec<String> = m
        .iter()
        .map(|r| {
            r.iter()
                .map(|v| format!("{v:.6}"))
                .collect::<Vec<_>>()
                .join(" & ")
        })
        .collect();
    format!(
        "\\begin{{bmatrix}} {} \\end{{bmatrix}}",
        rows.join(" \\\\ ")
    )
}

fn latex_escape(s: &str) -> String {
    s.replace('_', "\\_")
}

fn item_latex(it: &ItemReport) -> String {
    let mut s = format!("\\subsection*{{{}}}\n", latex_escape(&it.name));
    if let Some(m) = &it.model {
        s += "\\begin{align*}\n";
        let n_out = m.outputs.len();
        let mut lines = Vec::new();
        for (i, out) in m.outputs.iter().enumerate() {
            let y = if n_out == 1 {
                "y".to_string()
            } else {
                format!("y_{{{}}}", i + 1)
            };
            for (k, l) in out.lie_derivatives.iter().enumerate() {
                lines.push(format!("{} &= {}", latex_dot(&y, k), l.latex));
            }
            lines.push(format!(
                "{} &= {}",
                latex_dot(&y, out.relative_degree),
                highest_derivative(out, &it.inputs, true)
            ));
        }
        for (j, u) in m.control_law.iter().enumerate() {
            let name = it.inputs.get(j).cloned().unwrap_or_default();
            lines.push(format!("{} &= {}", latex_escape(&name), u.latex));
        }
        s += &lines.join(" \\\\\n");
        s += "\n\\end{align*}\n";
        let r: Vec<String> = m
            .outputs
            .iter()
            .map(|o| o.relative_degree.to_string())
            .collect();
        s += &format!(
            "Relative degree $({})$, zero dynamics of dimension ${}$.\n",
            r.join(", "),
            m.zero_dynamics_dim
        );
    }
    if let Some(p) = &it.mpc {
        s += &format!(
            "Condensed MPC with $N = {}$, $\\operatorname{{cond}}(H) = {:.4e}$:\n\\[ A = {}, \\quad B = {} \\]\n",
            p.horizon,
            p.cond_h,
            latex_matrix(&p.a),
            latex_matrix(&p.b)
        );
    }
    if let Some(p) = &it.nf_mpc {
        s += &format!(
            "MPC on the exact normal form (2.171) with $N = {}$, $T_s = {}$, $\\operatorname{{cond}}(H) \\approx {:.4e}$, later stages: {}:\n\\[ z_{{k+1}} = A z_k + B v_k, \\quad A = {}, \\quad B = {} \\]\n",
            p.horizon,
            p.sample_time,
            p.cond_h,
            latex_escape(&p.later_stages),
            latex_matrix(&p.a),
            latex_matrix(&p.b)
        );
        for l in p.description.iter().filter(|l| !l.is_empty()) {
            s += &format!("{}\n\n", latex_escape(l));
        }
    }
    s
}

fn latex_dot(y: &str, k: usize) -> String {
    match k {
        0 => y.to_string(),
        1 => format!("\\dot{{{y}}}"),
        2 => format!("\\ddot{{{y}}}"),
        _ => format!("{y}^{{({k})}}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(m: &str) -> Formula {
        Formula {
            math: m.into(),
            latex: m.into(),
        }
    }

    fn predator_prey() -> ItemReport {
        ItemReport {
            name: "PredatorPrey".into(),
            states: vec!["x1".into(), "x2".into()],
            inputs: vec!["u".into()],
            params: vec![],
            model: Some(ModelReport {
                f: vec![f("x1^2 + x2"), f("x1")],
                g: vec![vec![f("0"), f("1")]],
                outputs: vec![OutputReport {
                    expr: f("x1"),
                    relative_degree: 2,
                    lie_derivatives: vec![f("x1"), f("x1^2 + x2")],
                    lie_f_r: f("2*x1*(x1^2 + x2) + x1"),
                    decoupling_row: vec![f("1")],
                }],
                zero_dynamics_dim: 0,
                decoupling_det: Some(f("1")),
                control_law: vec![f("-2*x1*(x1^2 + x2) - x1 + v")],
                virtual_inputs: vec!["v".into()],
                linearizability: None,
                notes: vec![],
            }),
            mpc: None,
            nf_mpc: None,
            nmpc: None,
        }
    }

    #[test]
    fn json_has_the_contract_keys() {
        let s = render(&[predator_prey()], Format::Json);
        let v: Value = serde_json::from_str(&s).unwrap();
        let out = &v["items"][0]["outputs"][0];
        assert_eq!(out["relative_degree"], 2);
        assert_eq!(out["lie_derivatives"][1], "x1^2 + x2");
        assert_eq!(out["lie_f_r"], "2*x1*(x1^2 + x2) + x1");
        assert_eq!(out["decoupling_row"][0], "1");
        assert_eq!(v["items"][0]["name"], "PredatorPrey");
    }

    #[test]
    fn markdown_reads_like_the_seed() {
        let s = render(&[predator_prey()], Format::Markdown);
        assert!(s.contains("ẏ = x1^2 + x2"), "{s}");
        assert!(s.contains("ÿ = 2*x1*(x1^2 + x2) + x1 + u"), "{s}");
        assert!(s.contains("z = (y, ẏ)"), "{s}");
        assert!(s.contains("u = -2*x1*(x1^2 + x2) - x1 + v"), "{s}");
    }

    #[test]
    fn latex_uses_dots() {
        let s = render(&[predator_prey()], Format::Latex);
        assert!(s.contains("\\ddot{y} &= 2*x1*(x1^2 + x2) + x1 + u"), "{s}");
    }
}
