//! sweep.png: the worst follower's final containment error and the
//! image-error settling time against the first axis, one line per value
//! of the second (medians; bars: min–max over seeds; dots: every run).

use std::path::Path;

use super::SweepRow;
use crate::error::Result;
use crate::record::plots::{Panel, Series, Spread, spread_figure};

fn median(sorted: &[f64]) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[n / 2],
        n => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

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
    // A numeric first axis is drawn to scale; any other, as categories.
    let numeric: Option<Vec<f64>> = first.iter().map(|v| v.parse::<f64>().ok()).collect();
    let level = |k: usize| numeric.as_ref().map_or(k as f64, |x| x[k]);
    let series = |value: &dyn Fn(&SweepRow) -> f64| -> Vec<Series> {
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
                    .map(|(k, x)| {
                        let mut values: Vec<f64> = rows
                            .iter()
                            .filter(|r| r.values.first() == Some(x) && r.values.get(1) == line)
                            .map(value)
                            .collect();
                        values.sort_by(f64::total_cmp);
                        let finite: Vec<f64> = values.iter().cloned().filter(|v| v.is_finite()).collect();
                        Spread {
                            level: level(k),
                            median: median(&finite),
                            min: finite.first().copied().unwrap_or(f64::NAN),
                            max: finite.last().copied().unwrap_or(f64::NAN),
                            values,
                        }
                    })
                    .collect();
                Series {
                    label: match line {
                        Some(v) => format!("{} = {v}", keys[1]),
                        None => "median (bars: min–max over seeds)".into(),
                    },
                    spreads,
                }
            })
            .collect()
    };
    let containment = series(&|r| r.metrics.max_final_containment_error_m * 1e3);
    let settling = series(&|r| r.metrics.max_image_settling_time_s);
    let x_label = keys.first().map_or("run", String::as_str);
    spread_figure(
        path,
        x_label,
        numeric.is_none().then_some(first.as_slice()),
        &[
            Panel {
                title: "final containment error (worst follower)",
                y_label: "error (mm)",
                series: &containment,
            },
            Panel {
                title: "image-error settling time (last follower)",
                y_label: "time (s)",
                series: &settling,
            },
        ],
    )
}
