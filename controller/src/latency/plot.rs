//! The distributions as one SVG (plotters): the fraction of samples at or below a latency,
//! against the latency on a log axis, one curve per measurement.

use super::measurement::Measurement;
use super::report::Report;
use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::coord::combinators::IntoLogRange;
use plotters::prelude::*;
use std::path::Path;

/// Curve colours, one per measurement in table order.
const COLORS: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(174, 199, 232),
    RGBColor(214, 39, 40),
    RGBColor(255, 152, 150),
    RGBColor(44, 160, 44),
    RGBColor(152, 223, 138),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(227, 119, 194),
];

/// Writes the plot of `report` to `path` (SVG, 1200 x 700): the rows with a distribution
/// (the per-tick compute rows have percentiles only).
pub fn write_svg(report: &Report, path: &Path) -> Result<()> {
    let mut rows = report.rows();
    rows.retain(|(_, m)| !m.cdf.is_empty());
    let range = latency_range(&rows);
    let root = SVGBackend::new(path, (1200, 700)).into_drawing_area();
    draw(&root, &rows, range)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("drawing {}", path.display()))
}

/// The latency axis: the least latency with samples at or below it to the greatest, with a
/// margin (1 to 10^4 us when the rows have none).
fn latency_range(rows: &[(&str, &Measurement)]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (_, m) in rows {
        for p in m.cdf.iter().filter(|p| p[0] > 0.0) {
            if p[1] > 0.0 {
                lo = lo.min(p[0]);
            }
            hi = hi.max(p[0]);
        }
    }
    if !(lo.is_finite() && hi > lo) {
        lo = 1.0;
        hi = 1e4;
    }
    (lo * 0.8, hi * 1.25)
}

/// Draws the chart on `root`: one curve a row over the latencies `lo..hi`, and the legend.
fn draw<'a>(
    root: &'a DrawingArea<SVGBackend<'_>, Shift>,
    rows: &[(&str, &Measurement)],
    (lo, hi): (f64, f64),
) -> Result<(), Box<dyn std::error::Error + 'a>> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(
            "Latency distributions: round trips between two processes, the loop's tick to command and period",
            ("sans-serif", 22),
        )
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d((lo..hi).log_scale(), 0.0f64..1.0f64)?;
    chart
        .configure_mesh()
        .x_desc("latency [us] (log scale)")
        .y_desc("fraction of samples <= latency")
        .x_label_formatter(&|v| {
            if *v < 1.0 {
                format!("{v:.1}")
            } else {
                format!("{v:.0}")
            }
        })
        .draw()?;
    for (i, (key, m)) in rows.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let points: Vec<(f64, f64)> = m
            .cdf
            .iter()
            .filter(|p| p[0] >= lo)
            .map(|p| (p[0], p[1]))
            .collect();
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))?
            .label(format!("{key} (p50 {:.1} us)", m.p50_us))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
