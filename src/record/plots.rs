//! Figures (plotters), PNG and SVG, with an embedded font (DejaVu Sans) so
//! that text renders on a machine with no fonts installed.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::error::{Error, Result};

pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a valid TTF shipped inside the dejavu crate.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

/// One series of a figure: a statistic of runs against the noise level.
pub struct Spread {
    pub level: f64,
    pub median: f64,
    pub min: f64,
    pub max: f64,
    /// Every run's value, drawn as points.
    pub values: Vec<f64>,
}

/// A panel: title, y label, spreads.
pub struct Panel<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub spreads: &'a [Spread],
}

/// Side-by-side panels of median (line), min–max (bars) and runs (dots)
/// against noise; written as PNG to `path`.
pub fn spread_figure(path: &Path, x_label: &str, panels: &[Panel]) -> Result<()> {
    register_fonts();
    super::draw_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (560 * panels.len() as u32, 440)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let areas = root.split_evenly((1, panels.len()));
        for (area, panel) in areas.iter().zip(panels) {
            let xs: Vec<f64> = panel.spreads.iter().map(|s| s.level).collect();
            let (x0, x1) = (
                xs.iter().cloned().fold(f64::INFINITY, f64::min),
                xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            );
            let pad = ((x1 - x0) * 0.05).max(0.1);
            let y1 = panel
                .spreads
                .iter()
                .flat_map(|s| s.values.iter().cloned().chain([s.max]))
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max)
                * 1.1
                + 1e-9;
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0..y1)
                .map_err(|e| plot_error(path, e))?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(panel.y_label)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()
                .map_err(|e| plot_error(path, e))?;
            let blue = RGBColor(31, 119, 180);
            for s in panel.spreads {
                if s.min.is_finite() && s.max.is_finite() {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(s.level, s.min), (s.level, s.max)],
                            blue.stroke_width(2),
                        )))
                        .map_err(|e| plot_error(path, e))?;
                }
                chart
                    .draw_series(
                        s.values
                            .iter()
                            .filter(|v| v.is_finite())
                            .map(|&v| Circle::new((s.level, v), 3, blue.mix(0.5).filled())),
                    )
                    .map_err(|e| plot_error(path, e))?;
            }
            chart
                .draw_series(LineSeries::new(
                    panel
                        .spreads
                        .iter()
                        .filter(|s| s.median.is_finite())
                        .map(|s| (s.level, s.median)),
                    blue.stroke_width(3),
                ))
                .map_err(|e| plot_error(path, e))?
                .label("median (bars: min–max over seeds)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(3)));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font(("sans-serif", 13))
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| plot_error(path, e))?;
        }
        root.present().map_err(|e| plot_error(path, e))
    })
}
