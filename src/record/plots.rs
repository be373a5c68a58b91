//! Figures (plotters), PNG and SVG, with an embedded font (DejaVu Sans) so
//! that text renders on a machine with no fonts installed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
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

/// A drawing error, as an error writing `path`.
pub(super) fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

/// Writes a `size` figure as a PNG at `path`: drawn by `draw` on white in
/// memory (nothing is written if drawing fails), then written atomically
/// as the frames are (plotters' own encoder would build a second, older
/// `image` crate).
pub(super) fn png_figure(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<()> {
    let mut rgb = vec![0; 3 * (size.0 * size.1) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        draw(&root)?;
        root.present().map_err(|e| plot_error(path, e))?;
    }
    super::png::write_rgb_png(path, &rgb, size)
}

/// A statistic of runs at one point of the x axis: a centre (the mean,
/// say) with an interval about it (its confidence interval), and every
/// run's value.
pub struct Spread {
    pub level: f64,
    pub centre: f64,
    pub low: f64,
    pub high: f64,
    /// Every run's value, drawn as points.
    pub values: Vec<f64>,
}

/// One line of a panel: a label and its spreads along x.
pub struct Series {
    pub label: String,
    pub spreads: Vec<Spread>,
}

/// A panel: title, y label, one or more series.
pub struct Panel<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
}

/// `x` with at most four decimals and no trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// Line colours (matplotlib's tab10).
const TAB10: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Side-by-side panels of centres (marks, joined by lines along a numeric
/// x), intervals (bars) and runs (dots) against x, one colour per series;
/// written as PNG to `path`. With `ticks`, x is categorical: spread
/// `level` k is drawn at k and labelled `ticks[k]`, and the centres are
/// not joined (categories have no order a line between them would mean).
pub fn spread_figure(path: &Path, x_label: &str, ticks: Option<&[String]>, panels: &[Panel]) -> Result<()> {
    register_fonts();
    png_figure(path, (560 * panels.len() as u32, 440), |root| {
        let areas = root.split_evenly((1, panels.len()));
        for (area, panel) in areas.iter().zip(panels) {
            let spreads = || panel.series.iter().flat_map(|s| &s.spreads);
            let (x0, x1) = spreads().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                (lo.min(s.level), hi.max(s.level))
            });
            let (x0, x1) = if x0.is_finite() { (x0, x1) } else { (0.0, 1.0) };
            let pad = ((x1 - x0) * 0.05).max(0.1);
            // With no finite value at all (no run settled, say) the axis
            // still spans something readable.
            let top = spreads()
                .flat_map(|s| s.values.iter().cloned().chain([s.high]))
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            // Headroom above the data for the legend.
            let y1 = if top > 0.0 { top * 1.35 } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0..y1)
                .map_err(|e| plot_error(path, e))?;
            let tick_label = |x: &f64| match ticks {
                Some(t) if (x - x.round()).abs() < 1e-6 && x.round() >= 0.0 => {
                    t.get(x.round() as usize).cloned().unwrap_or_default()
                }
                Some(_) => String::new(),
                None => short(*x),
            };
            // Category names (law names, say) shrink to fit side by side:
            // a character is about 0.55 em wide.
            let label_size = ticks.map_or(14.0, |t| {
                let per_tick = chart.plotting_area().dim_in_pixel().0 as f64 / t.len().max(1) as f64;
                let longest = t.iter().map(|l| l.chars().count()).max().unwrap_or(1).max(1) as f64;
                (per_tick / (0.55 * longest)).clamp(9.0, 14.0)
            });
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(x_label)
                .y_desc(panel.y_label)
                .x_label_formatter(&tick_label)
                .label_style(("sans-serif", 14))
                .x_label_style(("sans-serif", label_size))
                .axis_desc_style(("sans-serif", 16));
            if let Some(t) = ticks {
                mesh.x_labels(t.len().max(2));
            }
            mesh.draw().map_err(|e| plot_error(path, e))?;
            let n = panel.series.len();
            for (k, series) in panel.series.iter().enumerate() {
                let colour = TAB10[k % TAB10.len()];
                // Series side by side, so that bars at one x do not hide
                // each other.
                let shift = (k as f64 - (n as f64 - 1.0) / 2.0) * 0.15 * pad;
                for s in &series.spreads {
                    let x = s.level + shift;
                    if s.low.is_finite() && s.high.is_finite() {
                        let cap = 0.04 * pad;
                        chart
                            .draw_series([
                                PathElement::new(vec![(x, s.low), (x, s.high)], colour.stroke_width(2)),
                                PathElement::new(vec![(x - cap, s.low), (x + cap, s.low)], colour.stroke_width(2)),
                                PathElement::new(vec![(x - cap, s.high), (x + cap, s.high)], colour.stroke_width(2)),
                            ])
                            .map_err(|e| plot_error(path, e))?;
                    }
                    chart
                        .draw_series(
                            s.values
                                .iter()
                                .filter(|v| v.is_finite())
                                .map(|&v| Circle::new((x, v), 3, colour.mix(0.5).filled())),
                        )
                        .map_err(|e| plot_error(path, e))?;
                }
                // Along a numeric x the centres' line breaks where a level
                // has no finite centre (no run settled, say) rather than
                // bridging it; categories are never joined. Every centre
                // gets a mark. An empty line keeps the legend entry of a
                // series with no finite centre at all.
                let mut segments: Vec<&[Spread]> = if ticks.is_some() {
                    series.spreads.chunks(1).filter(|s| s[0].centre.is_finite()).collect()
                } else {
                    series
                        .spreads
                        .split(|s| !s.centre.is_finite())
                        .filter(|run| !run.is_empty())
                        .collect()
                };
                if segments.is_empty() {
                    segments.push(&[]);
                }
                for (k, run) in segments.iter().enumerate() {
                    let drawn = chart
                        .draw_series(
                            LineSeries::new(run.iter().map(|s| (s.level + shift, s.centre)), colour.stroke_width(3))
                                .point_size(5),
                        )
                        .map_err(|e| plot_error(path, e))?;
                    if k == 0 {
                        drawn
                            .label(series.label.as_str())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3)));
                    }
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 13))
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| plot_error(path, e))?;
        }
        Ok(())
    })
}
