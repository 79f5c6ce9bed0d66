//! SVG plots of closed-loop runs (feature `plot`): outputs with their references, held inputs
//! as stairs, constraints as labelled lines, one unit per axis.
//!
//! ```
//! use mpc::plot::{Figure, Panel};
//!
//! let t: Vec<f64> = (0..50).map(|k| 0.1 * k as f64).collect();
//! let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t).exp()).collect();
//! let u: Vec<f64> = t.iter().map(|t| (-t).exp().min(0.8)).collect();
//! let svg = Figure::new("step response", &t, "s")
//!     .panel(Panel::new("position", "m").line("y", &y).reference("y_ref", &vec![1.0; t.len()]))
//!     .panel(Panel::new("force", "N").stairs("u", &u).limit("u_max", 0.8))
//!     .to_svg()
//!     .unwrap();
//! assert!(svg.starts_with("<svg") && svg.contains("u_max"));
//! ```
//!
//! Drawing uses plotters' SVG backend, which needs no system fonts. Non-finite samples are left
//! out of the curves (a gap), never drawn as zero.

use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A line through the samples (a measured or simulated signal).
    Line,
    /// A staircase: sample k held over [t_k, t_(k+1)) (a zero-order-hold input).
    Stairs,
    /// A dashed line (a reference).
    Reference,
}

/// One curve of a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// One value per time sample.
    pub values: Vec<f64>,
    /// How it is drawn.
    pub style: Style,
}

/// A horizontal constraint line, labelled with its name and value.
#[derive(Clone, Debug)]
pub struct Limit {
    /// Label, e.g. `u_max`.
    pub name: String,
    /// Level.
    pub value: f64,
}

/// One panel: curves sharing one physical unit on the vertical axis.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// Unit of every curve of the panel (the vertical axis label), e.g. `rad`.
    pub unit: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Constraint lines.
    pub limits: Vec<Limit>,
}

impl Panel {
    /// An empty panel whose vertical axis is in `unit`.
    pub fn new(title: &str, unit: &str) -> Self {
        Panel {
            title: title.into(),
            unit: unit.into(),
            series: Vec::new(),
            limits: Vec::new(),
        }
    }
    fn with(mut self, name: &str, values: &[f64], style: Style) -> Self {
        self.series.push(Series {
            name: name.into(),
            values: values.to_vec(),
            style,
        });
        self
    }
    /// Adds a signal drawn as a line.
    pub fn line(self, name: &str, values: &[f64]) -> Self {
        self.with(name, values, Style::Line)
    }
    /// Adds a held input drawn as stairs.
    pub fn stairs(self, name: &str, values: &[f64]) -> Self {
        self.with(name, values, Style::Stairs)
    }
    /// Adds a reference drawn dashed.
    pub fn reference(self, name: &str, values: &[f64]) -> Self {
        self.with(name, values, Style::Reference)
    }
    /// Adds a labelled constraint line (an infinite or ±1e30 level is skipped: no bound).
    pub fn limit(mut self, name: &str, value: f64) -> Self {
        if value.is_finite() && value.abs() < 1e30 {
            self.limits.push(Limit {
                name: name.into(),
                value,
            });
        }
        self
    }
    /// The vertical range covering every finite sample and limit, padded.
    fn range(&self) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let samples = self.series.iter().flat_map(|s| s.values.iter().copied());
        for v in samples
            .chain(self.limits.iter().map(|l| l.value))
            .filter(|v| v.is_finite())
        {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            (lo, hi) = (-1.0, 1.0);
        }
        let pad = ((hi - lo) * 0.08).max(1e-9 * (1.0 + hi.abs()));
        (lo - pad, hi + pad)
    }
}

/// Why a figure could not be drawn.
#[derive(Clone, Debug, PartialEq)]
pub enum PlotError {
    /// A series has a different number of samples than the time axis.
    Length {
        /// The series' name.
        series: String,
        /// Its number of samples.
        len: usize,
        /// The number of time samples.
        time: usize,
    },
    /// The time axis is empty, not finite, or not increasing.
    Time,
    /// Drawing or writing failed (the backend's message).
    Backend(String),
}

impl core::fmt::Display for PlotError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlotError::Length { series, len, time } => write!(
                f,
                "series `{series}` has {len} samples but the time axis has {time}"
            ),
            PlotError::Time => {
                f.write_str("the time axis must be finite, non-empty and increasing")
            }
            PlotError::Backend(e) => write!(f, "drawing failed: {e}"),
        }
    }
}

impl std::error::Error for PlotError {}

fn backend<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Backend(format!("{e:?}"))
}

/// A constraint level as a label: at most four decimals, exponent form for very small or
/// large magnitudes.
fn level(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        return format!("{v:.3e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Panels stacked over one time axis.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Title above the panels.
    pub title: String,
    /// Sample times.
    pub time: Vec<f64>,
    /// Unit of the time axis, e.g. `s`.
    pub time_unit: String,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// An empty figure over the sample times `time` (in `time_unit`).
    pub fn new(title: &str, time: &[f64], time_unit: &str) -> Self {
        Figure {
            title: title.into(),
            time: time.to_vec(),
            time_unit: time_unit.into(),
            panels: Vec::new(),
        }
    }

    /// Adds a panel below the others.
    pub fn panel(mut self, panel: Panel) -> Self {
        self.panels.push(panel);
        self
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        self.check()?;
        let mut out = String::new();
        let height = 260 * self.panels.len().max(1) as u32 + 40;
        {
            let root = SVGBackend::with_string(&mut out, (900, height)).into_drawing_area();
            self.draw(root)?;
        }
        Ok(out)
    }

    /// Writes the figure as an SVG file at `path` (its folder is created if missing).
    pub fn write_svg(&self, path: impl AsRef<Path>) -> Result<(), PlotError> {
        let svg = self.to_svg()?;
        let path = path.as_ref();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| PlotError::Backend(e.to_string()))?;
        }
        std::fs::write(path, svg).map_err(|e| PlotError::Backend(e.to_string()))
    }

    fn check(&self) -> Result<(), PlotError> {
        let t = &self.time;
        if t.is_empty() || t.iter().any(|v| !v.is_finite()) || t.windows(2).any(|w| w[1] <= w[0]) {
            return Err(PlotError::Time);
        }
        for s in self.panels.iter().flat_map(|p| &p.series) {
            if s.values.len() != t.len() {
                return Err(PlotError::Length {
                    series: s.name.clone(),
                    len: s.values.len(),
                    time: t.len(),
                });
            }
        }
        Ok(())
    }

    /// End of the time axis: one more sample period after the last sample, so the last held
    /// input shows its full step.
    fn t_end(&self) -> f64 {
        let t = &self.time;
        match t.len() {
            0 => 1.0,
            1 => t[0] + 1.0,
            n => t[n - 1] + (t[n - 1] - t[n - 2]),
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), PlotError> {
        root.fill(&WHITE).map_err(backend)?;
        let root = root
            .titled(&self.title, ("sans-serif", 22))
            .map_err(backend)?;
        let areas = root.split_evenly((self.panels.len().max(1), 1));
        for (area, panel) in areas.iter().zip(&self.panels) {
            self.draw_panel(area, panel)?;
        }
        root.present().map_err(backend)
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
        panel: &Panel,
    ) -> Result<(), PlotError> {
        let (t0, t1) = (self.time[0], self.t_end());
        let (lo, hi) = panel.range();
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(64)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(backend)?;
        chart
            .configure_mesh()
            .x_desc(format!("t [{}]", self.time_unit))
            .y_desc(format!("[{}]", panel.unit))
            .draw()
            .map_err(backend)?;
        for (k, s) in panel.series.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            for piece in self.pieces(s, t1) {
                let style = color.stroke_width(2);
                let drawn = if s.style == Style::Reference {
                    chart.draw_series(DashedLineSeries::new(piece, 8, 5, style))
                } else {
                    chart.draw_series(LineSeries::new(piece, style))
                };
                drawn.map_err(backend)?;
            }
            // The legend entry, once per series (an empty series still gets one).
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(backend)?
                .label(s.name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
        }
        for l in &panel.limits {
            let style = BLACK.mix(0.7).stroke_width(1);
            let (v, label) = (l.value, format!("{} = {}", l.name, level(l.value)));
            chart
                .draw_series(DashedLineSeries::new([(t0, v), (t1, v)], 4, 4, style))
                .map_err(backend)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (t0 + 0.01 * (t1 - t0), v),
                    ("sans-serif", 12).into_font().color(&BLACK.mix(0.8)),
                )))
                .map_err(backend)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(backend)
    }

    /// The points of a series, split at non-finite samples; stairs hold each sample until the
    /// next time (the last until `t_end`).
    fn pieces(&self, s: &Series, t_end: f64) -> Vec<Vec<(f64, f64)>> {
        let t = &self.time;
        let mut out = vec![Vec::new()];
        for (k, &v) in s.values.iter().enumerate() {
            if !v.is_finite() {
                if !out.last().is_some_and(Vec::is_empty) {
                    out.push(Vec::new());
                }
                continue;
            }
            let piece = out.last_mut().expect("never empty");
            piece.push((t[k], v));
            if s.style == Style::Stairs {
                piece.push((t.get(k + 1).copied().unwrap_or(t_end), v));
            }
        }
        out.retain(|p| !p.is_empty());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stairs_hold_each_sample_until_the_next() {
        let f = Figure::new("f", &[0.0, 1.0, 2.0], "s");
        let s = Series {
            name: "u".into(),
            values: vec![1.0, f64::NAN, 3.0],
            style: Style::Stairs,
        };
        let p = f.pieces(&s, f.t_end());
        assert_eq!(
            p,
            vec![vec![(0.0, 1.0), (1.0, 1.0)], vec![(2.0, 3.0), (3.0, 3.0)]]
        );
    }

    #[test]
    fn levels_are_short() {
        assert_eq!(level(4.0), "4");
        assert_eq!(level(-0.25), "-0.25");
        assert_eq!(level(core::f64::consts::PI), "3.1416");
        assert_eq!(level(2e-7), "2.000e-7");
        assert_eq!(level(0.0), "0");
    }

    #[test]
    fn refuses_mismatched_lengths_and_bad_time() {
        let e = Figure::new("f", &[0.0, 1.0], "s")
            .panel(Panel::new("p", "m").line("y", &[1.0]))
            .to_svg()
            .unwrap_err();
        assert!(e.to_string().contains("`y` has 1 samples"), "{e}");
        let e = Figure::new("f", &[0.0, 0.0], "s").to_svg().unwrap_err();
        assert_eq!(e, PlotError::Time);
    }

    #[test]
    fn labels_units_limits_and_references() {
        let t = [0.0, 0.5, 1.0];
        let svg = Figure::new("run", &t, "s")
            .panel(
                Panel::new("angle", "rad")
                    .line("θ", &[0.0, 0.5, 0.9])
                    .reference("θ_ref", &[1.0; 3])
                    .limit("θ_max", 1.2)
                    .limit("none", 1e30),
            )
            .panel(Panel::new("torque", "N·m").stairs("u", &[2.0, 1.0, 0.0]))
            .to_svg()
            .unwrap();
        for want in ["t [s]", "[rad]", "[N·m]", "θ_max = 1.2", "θ_ref", "u"] {
            assert!(svg.contains(want), "missing {want}");
        }
        assert!(!svg.contains("none ="), "an absent bound is not drawn");
    }
}
