//! The plots the closed-loop examples write are produced and are well-formed SVG.

#[path = "../examples/common/plot.rs"]
mod plot;

use plot::{Panel, Series};

#[test]
fn closed_loop_plot_is_well_formed_svg() {
    let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
    let y: Vec<f64> = t.iter().map(|t| (-t).exp() * (3.0 * t).cos()).collect();
    let u: Vec<f64> = t
        .iter()
        .map(|t| (-(t - 2.0) * 2.0).tanh().clamp(-0.8, 0.8))
        .collect();
    let path = plot::write_svg(
        "test_plot",
        "closed loop & <test>",
        &t,
        &[
            Panel {
                title: "output",
                series: vec![Series {
                    name: "y",
                    values: &y,
                }],
                bounds: vec![],
            },
            Panel {
                title: "input",
                series: vec![Series {
                    name: "u",
                    values: &u,
                }],
                bounds: vec![("u_min", -0.8), ("u_max", 0.8)],
            },
        ],
    )
    .expect("plot written");
    let svg = std::fs::read_to_string(&path).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    // One polyline per curve and per bound line at least.
    let lines = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "polyline" || n.tag_name().name() == "path")
        .count();
    assert!(lines >= 4, "{lines} line elements");
    assert!(svg.contains("u_max"));
}
