//! The examples' plots: a thin layer over the library's [`mpc::plot`] (feature `plot`) that
//! groups channels by unit and writes `target/plots/<name>.svg`.

use mpc::plot::{Figure, Panel as LibPanel};
use std::path::PathBuf;

/// One curve of a panel.
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// One value per time sample.
    pub values: &'a [f64],
}

/// One panel (outputs, inputs, …) with its curves and horizontal bound lines.
pub struct Panel<'a> {
    /// Panel caption.
    pub title: &'a str,
    /// The curves.
    pub series: Vec<Series<'a>>,
    /// Horizontal lines, e.g. input limits `("u_max", 1.0)`.
    pub bounds: Vec<(&'a str, f64)>,
}

/// Where plots go: `target/plots/` (or `$CARGO_TARGET_DIR/plots/`).
pub fn plot_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            // The workspace's target folder, whichever package compiled this file.
            let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
            let root = if here.join("examples").is_dir() {
                here
            } else {
                here.parent().map_or(here.clone(), PathBuf::from)
            };
            root.join("target")
        });
    target.join("plots")
}

/// The unit written in brackets at the end of a channel name, `"θ [rad]"` → `rad`.
fn unit_of(name: &str) -> Option<&str> {
    let open = name.rfind('[')?;
    name[open + 1..].strip_suffix(']').map(str::trim)
}

/// Draws the panels stacked over the time axis `t` (seconds) into `target/plots/<name>.svg`
/// and returns the path; each panel's unit is the bracketed unit of its first curve.
pub fn write_svg(name: &str, title: &str, t: &[f64], panels: &[Panel]) -> Result<PathBuf, String> {
    let mut fig = Figure::new(title, t, "s");
    for p in panels {
        let unit = p
            .series
            .first()
            .and_then(|s| unit_of(s.name))
            .unwrap_or("-");
        let mut lp = LibPanel::new(p.title, unit);
        for s in &p.series {
            lp = lp.line(s.name, s.values);
        }
        for (b, v) in &p.bounds {
            lp = lp.limit(b, *v);
        }
        fig = fig.panel(lp);
    }
    let path = plot_dir().join(format!("{name}.svg"));
    fig.write_svg(&path).map_err(|e| e.to_string())?;
    Ok(path)
}

/// A closed-loop run sampled over time: the outputs and inputs at every sample, and the
/// output references if the run has any.
#[derive(Default)]
pub struct Log {
    /// Sample times.
    pub t: Vec<f64>,
    /// Outputs, one row per output channel.
    pub y: Vec<Vec<f64>>,
    /// Inputs, one row per input channel (held over each sample).
    pub u: Vec<Vec<f64>>,
    /// Output references, one row per output channel (empty if never pushed).
    pub r: Vec<Vec<f64>>,
}

fn push_rows(rows: &mut Vec<Vec<f64>>, v: &[f64]) {
    rows.resize(v.len(), Vec::new());
    for (row, v) in rows.iter_mut().zip(v) {
        row.push(*v);
    }
}

impl Log {
    /// Records one sample.
    pub fn push(&mut self, t: f64, y: &[f64], u: &[f64]) {
        self.t.push(t);
        push_rows(&mut self.y, y);
        push_rows(&mut self.u, u);
    }

    /// Records the output reference of the last sample (call after `push`, at every sample).
    pub fn push_reference(&mut self, y_ref: &[f64]) {
        push_rows(&mut self.r, y_ref);
    }

    /// Writes `target/plots/<name>.svg` and prints where it went. Channels are grouped into
    /// one panel per unit (the bracketed suffix of their names, `"θ [rad]"`), so every vertical
    /// axis has one unit; references are drawn dashed beside their outputs, inputs as stairs
    /// (held over each sample). A bound goes to the panel whose unit its name brackets, else to
    /// the first panel of its kind.
    pub fn write(
        &self,
        name: &str,
        title: &str,
        (y_names, y_bounds): (&[&str], &[(&str, f64)]),
        (u_names, u_bounds): (&[&str], &[(&str, f64)]),
    ) {
        let mut fig = Figure::new(title, &self.t, "s");
        for p in self.panels("outputs", y_names, &self.y, y_bounds, false) {
            fig = fig.panel(p);
        }
        for p in self.panels("inputs", u_names, &self.u, u_bounds, true) {
            fig = fig.panel(p);
        }
        let path = plot_dir().join(format!("{name}.svg"));
        match fig.write_svg(&path) {
            Ok(()) => println!("plot: {}", path.display()),
            Err(e) => eprintln!("plot not written: {e}"),
        }
    }

    fn panels(
        &self,
        kind: &str,
        names: &[&str],
        rows: &[Vec<f64>],
        bounds: &[(&str, f64)],
        held: bool,
    ) -> Vec<LibPanel> {
        let name = |i: usize| names.get(i).map_or(format!("#{i}"), |s| s.to_string());
        let mut units: Vec<String> = Vec::new();
        for i in 0..rows.len() {
            let u = unit_of(&name(i)).unwrap_or("-").to_string();
            if !units.contains(&u) {
                units.push(u);
            }
        }
        let mut panels: Vec<LibPanel> = units
            .iter()
            .map(|u| LibPanel::new(&format!("{kind} [{u}]"), u))
            .collect();
        for (i, row) in rows.iter().enumerate() {
            let n = name(i);
            let k = units
                .iter()
                .position(|u| u == unit_of(&n).unwrap_or("-"))
                .unwrap();
            let p = std::mem::replace(&mut panels[k], LibPanel::new("", ""));
            let p = if held {
                p.stairs(&n, row)
            } else {
                p.line(&n, row)
            };
            let p = match self.r.get(i).filter(|r| !held && r.len() == row.len()) {
                Some(r) => p.reference(&format!("{n} ref"), r),
                None => p,
            };
            panels[k] = p;
        }
        for (b, v) in bounds {
            let k = unit_of(b)
                .and_then(|u| units.iter().position(|x| x == u))
                .unwrap_or(0);
            if let Some(p) = panels.get_mut(k) {
                let taken = std::mem::replace(p, LibPanel::new("", ""));
                *p = taken.limit(b, *v);
            }
        }
        panels
    }
}
