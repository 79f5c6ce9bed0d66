//! SVG plots of closed-loop runs (plotters' SVG backend: no system fonts needed).

use plotters::prelude::*;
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
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/target")));
    target.join("plots")
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws the panels stacked over the time axis `t` into `target/plots/<name>.svg` and returns
/// the path.
pub fn write_svg(name: &str, title: &str, t: &[f64], panels: &[Panel]) -> Result<PathBuf, String> {
    let dir = plot_dir();
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = dir.join(format!("{name}.svg"));
    let height = 260 * panels.len().max(1) as u32 + 40;
    {
        let root = SVGBackend::new(&path, (900, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        let (t0, t1) = (
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(1.0),
        );
        for (area, panel) in areas.iter().zip(panels) {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for v in panel
                .series
                .iter()
                .flat_map(|s| s.values.iter().copied())
                .chain(panel.bounds.iter().map(|b| b.1))
                .filter(|v| v.is_finite())
            {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if !lo.is_finite() || !hi.is_finite() {
                (lo, hi) = (-1.0, 1.0);
            }
            let pad = ((hi - lo) * 0.08).max(1e-9);
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(t0..t1.max(t0 + 1e-9), (lo - pad)..(hi + pad))
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("t")
                .draw()
                .map_err(|e| e.to_string())?;
            for (k, s) in panel.series.iter().enumerate() {
                let color = COLORS[k % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(
                        t.iter().copied().zip(s.values.iter().copied()),
                        color.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
            }
            for (name, b) in &panel.bounds {
                let style = BLACK.mix(0.6).stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new([(t0, *b), (t1, *b)], 6, 4, style))
                    .map_err(|e| e.to_string())?
                    .label(*name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(path)
}
