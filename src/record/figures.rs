//! The paper's figures from a run's `timeseries.csv` (so `stereoservo plot
//! DIR` redraws them from a finished run): fig4 the followers' XY
//! trajectories with the leaders' hull at the start and the end, fig5 the
//! follower positions against time, fig6 the pseudo-depth σ of each
//! follower's target point, fig7 the image errors e = m_d − m, fig8 the
//! joint torques (with the actuators' limit where one is set). Each as
//! PNG and SVG, sized for a two-column paper figure at 2× (1000 × 700 px).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plots::{plot_error, png_figure};
use crate::error::{Error, Result};
use crate::model::hull::convex_hull;

/// Line colours (matplotlib's tab10): readable on white, unlike the
/// saturated marker palette.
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

/// The columns of a timeseries.csv, by name.
pub struct Timeseries {
    pub t: Vec<f64>,
    pub followers: Vec<String>,
    pub leaders: Vec<String>,
    columns: HashMap<String, Vec<f64>>,
}

impl Timeseries {
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| Error::io(path, std::io::Error::other("empty file")))?
            .split(',')
            .collect();
        let mut data: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
        for (k, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                return Err(Error::io(
                    path,
                    std::io::Error::other(format!(
                        "line {}: {} cells, header has {}",
                        k + 2,
                        cells.len(),
                        header.len()
                    )),
                ));
            }
            for (col, cell) in data.iter_mut().zip(cells) {
                col.push(if cell.is_empty() {
                    f64::NAN
                } else {
                    cell.parse().unwrap_or(f64::NAN)
                });
            }
        }
        let followers: Vec<String> = header
            .iter()
            .filter_map(|h| h.strip_suffix("_q1").map(str::to_string))
            .collect();
        let leaders: Vec<String> = header
            .iter()
            .filter_map(|h| h.strip_suffix("_x"))
            .filter(|id| !followers.iter().any(|f| f == id))
            .map(str::to_string)
            .collect();
        let mut columns: HashMap<String, Vec<f64>> = header.iter().map(|h| h.to_string()).zip(data).collect();
        let t = columns
            .remove("t")
            .ok_or_else(|| Error::io(path, std::io::Error::other("no `t` column")))?;
        Ok(Self {
            t,
            followers,
            leaders,
            columns,
        })
    }

    fn col(&self, name: &str) -> &[f64] {
        self.columns.get(name).map_or(&[], |v| v.as_slice())
    }
}

/// Writes `draw` as `<stem>.png` and `<stem>.svg` in `dir`.
fn both(
    dir: &Path,
    stem: &str,
    draw: impl Fn(&DrawingArea<SVGBackend, Shift>) -> Result<()>,
    draw_png: impl Fn(&DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    let size = (1000, 700);
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    png_figure(&png, size, draw_png)?;
    super::draw_atomic(&svg, |tmp| {
        let root = SVGBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(&svg, e))?;
        draw(&root)?;
        root.present().map_err(|e| plot_error(&svg, e))
    })?;
    Ok(vec![png, svg])
}

fn range(values: impl IntoIterator<Item = f64>, pad_frac: f64) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * pad_frac).max(1e-6);
    (lo - pad)..(hi + pad)
}

fn fig4<DB: DrawingBackend>(ts: &Timeseries, root: &DrawingArea<DB, Shift>, path: &Path) -> Result<()> {
    let xs = ts
        .followers
        .iter()
        .chain(&ts.leaders)
        .flat_map(|id| ts.col(&format!("{id}_x")).to_vec());
    let ys = ts
        .followers
        .iter()
        .chain(&ts.leaders)
        .flat_map(|id| ts.col(&format!("{id}_y")).to_vec());
    let mut chart = ChartBuilder::on(root)
        .caption(
            "Fig. 4 — follower trajectories and the leaders' hull",
            ("sans-serif", 26),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(range(xs, 0.08), range(ys, 0.08))
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    let last = ts.t.len().saturating_sub(1);
    for (k, style) in [(0usize, BLACK.mix(0.45).stroke_width(2)), (last, BLACK.stroke_width(2))] {
        let pts: Vec<nalgebra::Vector2<f64>> = ts
            .leaders
            .iter()
            .map(|id| nalgebra::Vector2::new(ts.col(&format!("{id}_x"))[k], ts.col(&format!("{id}_y"))[k]))
            .collect();
        let mut hull: Vec<(f64, f64)> = convex_hull(&pts).iter().map(|p| (p[0], p[1])).collect();
        if let Some(first) = hull.first().copied() {
            hull.push(first);
        }
        chart
            .draw_series(std::iter::once(PathElement::new(hull, style)))
            .map_err(|e| plot_error(path, e))?;
        chart
            .draw_series(pts.iter().map(|p| Circle::new((p[0], p[1]), 6, BLACK.filled())))
            .map_err(|e| plot_error(path, e))?;
    }
    for (i, id) in ts.followers.iter().enumerate() {
        let c = TAB10[i % TAB10.len()];
        let (x, y) = (ts.col(&format!("{id}_x")), ts.col(&format!("{id}_y")));
        chart
            .draw_series(LineSeries::new(
                x.iter().zip(y).map(|(a, b)| (*a, *b)),
                c.stroke_width(2),
            ))
            .map_err(|e| plot_error(path, e))?
            .label(id.as_str())
            .legend(move |(px, py)| PathElement::new(vec![(px, py), (px + 24, py)], c.stroke_width(3)));
        // Squares: hollow at the start, filled at the end (the paper's).
        for (k, filled) in [(0usize, false), (x.len().saturating_sub(1), true)] {
            if k < x.len() {
                let s = if filled { c.filled() } else { c.stroke_width(2) };
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((x[k], y[k])) + Rectangle::new([(-6, -6), (6, 6)], s),
                    ))
                    .map_err(|e| plot_error(path, e))?;
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 18))
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    Ok(())
}

/// Panels of per-follower curves against time, one panel per suffix;
/// with `limit`, dashed lines at ±limit (and the y range holding them).
fn time_panels<DB: DrawingBackend>(
    ts: &Timeseries,
    root: &DrawingArea<DB, Shift>,
    path: &Path,
    title: &str,
    panels: &[(&str, &str)],
    dashed_second: Option<&str>,
    limit: Option<f64>,
) -> Result<()> {
    let (top, body) = root.split_vertically(44);
    top.draw(&Text::new(title, (20, 10), ("sans-serif", 26)))
        .map_err(|e| plot_error(path, e))?;
    let areas = body.split_evenly((panels.len(), 1));
    let t_range = range(ts.t.iter().copied(), 0.0);
    for (area, (suffix, y_label)) in areas.iter().zip(panels) {
        let mut keys: Vec<String> = vec![suffix.to_string()];
        if let Some(second) = dashed_second {
            keys.push(second.to_string());
        }
        let values = ts
            .followers
            .iter()
            .flat_map(|id| {
                keys.iter()
                    .flat_map(|k| ts.col(&format!("{id}_{k}")).to_vec())
                    .collect::<Vec<_>>()
            })
            .chain(limit.into_iter().flat_map(|l| [-l, l]));
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(t_range.clone(), range(values, 0.05))
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(*y_label)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        if let Some(l) = limit {
            for level in [-l, l] {
                chart
                    .draw_series(DashedLineSeries::new(
                        [(t_range.start, level), (t_range.end, level)],
                        8,
                        6,
                        BLACK.stroke_width(1),
                    ))
                    .map_err(|e| plot_error(path, e))?;
            }
        }
        for (i, id) in ts.followers.iter().enumerate() {
            let c = TAB10[i % TAB10.len()];
            for (k, key) in keys.iter().enumerate() {
                let v = ts.col(&format!("{id}_{key}"));
                let points = ts.t.iter().zip(v).filter(|(_, y)| y.is_finite()).map(|(a, b)| (*a, *b));
                let style = if k == 0 {
                    c.stroke_width(2)
                } else {
                    c.mix(0.55).stroke_width(2)
                };
                let series = chart
                    .draw_series(LineSeries::new(points, style))
                    .map_err(|e| plot_error(path, e))?;
                if k == 0 {
                    series
                        .label(id.as_str())
                        .legend(move |(px, py)| PathElement::new(vec![(px, py), (px + 24, py)], c.stroke_width(3)));
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 16))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()
            .map_err(|e| plot_error(path, e))?;
    }
    Ok(())
}

/// Draws fig4–fig8 from `DIR/timeseries.csv` into `DIR/plots/`; returns
/// the files written.
pub fn write_figures(run_dir: &Path) -> Result<Vec<PathBuf>> {
    crate::record::plots::register_fonts();
    let ts = Timeseries::read(&run_dir.join("timeseries.csv"))?;
    let dir = run_dir.join("plots");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let mut out = Vec::new();
    let p = dir.join("fig4_trajectories");
    out.extend(both(
        &dir,
        "fig4_trajectories",
        |r| fig4(&ts, r, &p),
        |r| fig4(&ts, r, &p),
    )?);
    let p = dir.join("fig5_positions");
    let panels5 = [("x", "x (m)"), ("y", "y (m)")];
    out.extend(both(
        &dir,
        "fig5_positions",
        |r| time_panels(&ts, r, &p, "Fig. 5 — follower positions", &panels5, None, None),
        |r| time_panels(&ts, r, &p, "Fig. 5 — follower positions", &panels5, None, None),
    )?);
    let p = dir.join("fig6_pseudo_depth");
    let panels6 = [("sigma", "σ of the target point (px)")];
    out.extend(both(
        &dir,
        "fig6_pseudo_depth",
        |r| time_panels(&ts, r, &p, "Fig. 6 — pseudo-depth σ", &panels6, None, None),
        |r| time_panels(&ts, r, &p, "Fig. 6 — pseudo-depth σ", &panels6, None, None),
    )?);
    let p = dir.join("fig7_image_errors");
    let panels7 = [("e_x1", "e_x1 (px)"), ("e_y", "e_y (px)"), ("e_sigma", "e_σ (px)")];
    out.extend(both(
        &dir,
        "fig7_image_errors",
        |r| time_panels(&ts, r, &p, "Fig. 7 — image errors e = m_d − m", &panels7, None, None),
        |r| time_panels(&ts, r, &p, "Fig. 7 — image errors e = m_d − m", &panels7, None, None),
    )?);
    // The actuators' limit, where the run's summary says one was set.
    let limit = std::fs::read_to_string(run_dir.join("summary.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .and_then(|summary| summary["torque_limit_nm"].as_f64());
    let title8 = match limit {
        Some(l) => format!("Joint torques τ (dashed: the limit ±{l} N·m)"),
        None => "Joint torques τ".to_string(),
    };
    let p = dir.join("fig8_torques");
    let panels8 = [("tau1", "τ1 (N·m)"), ("tau2", "τ2 (N·m)")];
    out.extend(both(
        &dir,
        "fig8_torques",
        |r| time_panels(&ts, r, &p, &title8, &panels8, None, limit),
        |r| time_panels(&ts, r, &p, &title8, &panels8, None, limit),
    )?);
    Ok(out)
}
