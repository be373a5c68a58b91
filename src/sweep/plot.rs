//! sweep.png: each point's mean over its seeds with its 95 % Student-t
//! interval (bars; dots: every run; a third axis's values pooled) of the worst follower's steady-state
//! containment error and of the true image error, against the first axis,
//! one series per value of the second. A numeric first axis is drawn to
//! scale with the means joined; any other (a law, a centre layout) as
//! categories, points with their bars, not joined.

use std::path::Path;

use super::stats::MetricStats;
use super::{METRICS, SweepRow};
use crate::error::Result;
use crate::record::plots::{Panel, Series, Spread, spread_figure};

/// Distinct values in order of first appearance.
fn distinct<'a>(values: impl Iterator<Item = &'a String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for v in values {
        if !out.contains(v) {
            out.push(v.clone());
        }
    }
    out
}

/// Draws sweep.png for rows over the axes `keys`.
pub fn plot(path: &Path, keys: &[String], rows: &[SweepRow]) -> Result<()> {
    let first = distinct(rows.iter().filter_map(|r| r.values.first()));
    let second = distinct(rows.iter().filter_map(|r| r.values.get(1)));
    let numeric: Option<Vec<f64>> = first.iter().map(|v| v.parse::<f64>().ok()).collect();
    let level = |k: usize| numeric.as_ref().map_or(k as f64, |x| x[k]);
    let series = |metric: &str, scale: f64| -> Vec<Series> {
        let get = METRICS
            .iter()
            .find(|m| m.name == metric)
            .expect("a metric of sweep.csv")
            .get;
        let lines: Vec<Option<&String>> = if second.is_empty() {
            vec![None]
        } else {
            second.iter().map(Some).collect()
        };
        lines
            .into_iter()
            .map(|line| {
                let spreads = first
                    .iter()
                    .enumerate()
                    .filter_map(|(k, x)| {
                        // The runs at this x and line: a point's seeds (with
                        // a third axis, its values pooled).
                        let values: Vec<f64> = rows
                            .iter()
                            .filter(|r| r.values.first() == Some(x) && r.values.get(1) == line)
                            .map(|r| get(&r.metrics) * scale)
                            .collect();
                        if values.is_empty() {
                            return None;
                        }
                        let stats = MetricStats::of(&values);
                        Some(Spread {
                            level: level(k),
                            centre: stats.mean,
                            low: stats.ci95[0],
                            high: stats.ci95[1],
                            values,
                        })
                    })
                    .collect();
                Series {
                    label: match line {
                        Some(v) => format!("{} = {v}", keys[1]),
                        None => "mean (bars: 95 % interval over seeds)".into(),
                    },
                    spreads,
                }
            })
            .collect()
    };
    let containment = series("max_steady_containment_rms_m", 1e3);
    let image = series("rms_steady_image_error_px", 1.0);
    let x_label = keys.first().map_or("run", String::as_str);
    spread_figure(
        path,
        x_label,
        numeric.is_none().then_some(first.as_slice()),
        &[
            Panel {
                title: "steady containment error (worst follower, RMS)",
                y_label: "error (mm)",
                series: &containment,
            },
            Panel {
                title: "true image error (RMS over followers)",
                y_label: "error (px)",
                series: &image,
            },
        ],
    )
}
