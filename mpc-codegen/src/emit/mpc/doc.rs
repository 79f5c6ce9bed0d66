//! The model section of the controller's rustdoc: (A, B) with named rows and columns, Q, R,
//! the terminal ingredient and a table of the declared bounds, so that `cargo doc` shows what
//! the controller was compiled from.

use super::plan::Plan;
use crate::parse::mpc::{DeclModel, Terminal};
use crate::synth::names::{BoundRow, bound_rows};

/// Matrices wider or taller than this are summarised by their size (the `pub const` tables
/// hold them in full).
const MAX_SHOWN: usize = 12;

/// A number as short as it stays exact to 6 significant digits.
pub fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.5e}")
    }
}

/// A row-major matrix as aligned text with named rows and columns.
fn matrix(title: &str, data: &[f64], rows: &[String], cols: &[String]) -> String {
    let nc = cols.len();
    if rows.len() > MAX_SHOWN || nc > MAX_SHOWN || data.len() != rows.len() * nc {
        return format!("{title}: {}×{nc} (see the `pub const` table)\n", rows.len());
    }
    let cells: Vec<String> = data.iter().map(|v| num(*v)).collect();
    let w = cells
        .iter()
        .chain(cols)
        .map(|c| c.chars().count())
        .max()
        .unwrap_or(1);
    let wr = rows.iter().map(|r| r.chars().count()).max().unwrap_or(1);
    let mut s = format!("{title} =\n  {:wr$}", "");
    for c in cols {
        s += &format!("  {c:>w$}");
    }
    s += "\n";
    for (i, r) in rows.iter().enumerate() {
        s += &format!("  {r:wr$}");
        for c in &cells[i * nc..(i + 1) * nc] {
            s += &format!("  {c:>w$}");
        }
        s += "\n";
    }
    s
}

/// The bounds as a markdown table.
fn bounds_table(rows: &[BoundRow]) -> String {
    if rows.is_empty() {
        return "No input, rate, state or output bounds.\n".into();
    }
    let side = |b: Option<f64>| b.map_or("—".to_string(), num);
    let mut s = "| bounded | name | min | max |\n| --- | --- | ---: | ---: |\n".to_string();
    for r in rows {
        s += &format!(
            "| {} | `{}` | {} | {} |\n",
            r.kind,
            r.name,
            side(r.min),
            side(r.max)
        );
    }
    s
}

/// The "Model" section of the controller's documentation.
pub fn model(p: &Plan<'_>) -> String {
    let (s, d) = (p.s, p.decl);
    let nm = &s.names;
    let mut t = String::from("\n\n# Model\n\n");
    t += &format!(
        "x(k+1) = A x(k) + B u(k), sampled{}; states `{}`, inputs `{}`",
        match &d.model {
            DeclModel::Continuous { ts, .. } | DeclModel::External { ts: Some(ts) } => {
                format!(" by zero-order hold every {} s", num(ts.value))
            }
            _ => " as declared".into(),
        },
        nm.states.join("`, `"),
        nm.inputs.join("`, `"),
    );
    if !nm.outputs.is_empty() {
        t += &format!(", outputs y = C x `{}`", nm.outputs.join("`, `"));
    }
    if let Some((x, u)) = p.op {
        let v = |v: &[f64]| v.iter().map(|a| num(*a)).collect::<Vec<_>>().join(", ");
        t += &format!(
            ". The model is in deviations from the operating point x* = ({}), u* = ({}); the API \
             and the bounds below are absolute",
            v(x),
            v(u)
        );
    }
    t += ".\n\n```text\n";
    t += &matrix("A", &s.a, &nm.states, &nm.states);
    t += &matrix("B", &s.b, &nm.states, &nm.inputs);
    if !nm.outputs.is_empty() {
        t += &matrix("C", &s.c, &nm.outputs, &nm.states);
    }
    t += &matrix("Q", &d.q.value.data, &nm.states, &nm.states);
    t += &matrix("R", &d.r.value.data, &nm.inputs, &nm.inputs);
    t += &match &d.terminal {
        Terminal::Riccati => "P: the discrete algebraic Riccati solution (LQR cost-to-go)\n".into(),
        Terminal::None => "P: none (the seed's X = x(0..N−1))\n".into(),
        Terminal::Equality => "terminal equality x(N) = x_r\n".into(),
        Terminal::Given(m) => matrix("P", &m.data, &nm.states, &nm.states),
    };
    t += "```\n\n";
    t += &bounds_table(&bound_rows(d, nm, p.op));
    t += &pruning(p);
    t
}

/// The rows pruned for the declared box of states (`x0_min`, `x0_max`), if any.
fn pruning(p: &Plan<'_>) -> String {
    let s = p.s;
    if s.x0_lo.is_empty() {
        return String::new();
    }
    let abs = |v: &[f64]| -> String {
        let at = |j: usize| p.op.map_or(0.0, |(x, _)| x[j]);
        let v: Vec<String> = v.iter().enumerate().map(|(j, x)| num(x + at(j))).collect();
        v.join(", ")
    };
    let n = s.pruned.iter().filter(|m| m.is_some()).count();
    format!(
        "\n\n**Pruned rows** (`controller::prune`): for x(0) in the box [({}), ({})], {n} of \
         the {} rows of W z ≤ v (2.118) are implied by the simple input bounds (2.119) with a \
         margin, proved at compile time (`mpc-codegen report` lists each proof); a step whose \
         state is in the box leaves them out, any other step solves the full QP, and a change of \
         limits re-checks the proof.\n",
        abs(&s.x0_lo),
        abs(&s.x0_hi),
        s.m_in
    )
}
