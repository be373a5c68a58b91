//! sweep.csv: a column per varied key (named by the key), `seed`,
//! `status`, the metrics of [`RunMetrics`], `wall_s`; cells holding a
//! comma or a quote are quoted as RFC 4180 says. Read back for `sweep
//! merge`, which joins shards.

use std::fmt::Write as _;
use std::path::Path;

use super::{RunMetrics, SweepRow};
use crate::error::{Error, Result};

/// The metric columns, in order.
pub const METRIC_COLUMNS: [&str; 12] = [
    "max_final_containment_error_m",
    "max_hull_entry_time_s",
    "rms_image_error_px",
    "lost_measurements",
    "max_image_settling_time_s",
    "min_marker_distance_m",
    "path_crossings",
    "control_effort",
    "max_peak_torque_nm",
    "torque_variation_nm",
    "saturated_steps",
    "wall_s",
];

fn quoted(cell: &str) -> String {
    if cell.contains([',', '"', '\n']) {
        format!("\"{}\"", cell.replace('"', "\"\""))
    } else {
        cell.to_string()
    }
}

/// A line's cells, quotes undone.
fn cells(line: &str) -> Vec<String> {
    let (mut out, mut cell, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    out.push(cell);
    out
}

fn num(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { String::new() }
}

impl SweepRow {
    fn csv(&self) -> String {
        let m = &self.metrics;
        let mut cells: Vec<String> = self.values.iter().map(|v| quoted(v)).collect();
        cells.push(self.seed.to_string());
        cells.push(quoted(&self.status.replace('\n', " ")));
        cells.extend([
            num(m.max_final_containment_error_m),
            num(m.max_hull_entry_time_s),
            num(m.rms_image_error_px),
            m.lost_measurements.to_string(),
            num(m.max_image_settling_time_s),
            num(m.min_marker_distance_m),
            m.path_crossings.to_string(),
            num(m.control_effort),
            num(m.max_peak_torque_nm),
            num(m.torque_variation_nm),
            m.saturated_steps.to_string(),
            num(self.wall_s),
        ]);
        cells.join(",")
    }
}

/// The header of a sweep over `keys`.
pub fn header(keys: &[String]) -> String {
    let mut cells: Vec<String> = keys.iter().map(|k| quoted(k)).collect();
    cells.push("seed".into());
    cells.push("status".into());
    cells.extend(METRIC_COLUMNS.iter().map(|c| c.to_string()));
    cells.join(",")
}

/// sweep.csv text for rows over the axes `keys`.
pub fn to_csv(keys: &[String], rows: &[SweepRow]) -> String {
    let mut s = header(keys);
    s.push('\n');
    for r in rows {
        let _ = writeln!(s, "{}", r.csv());
    }
    s
}

/// Reads a sweep.csv: its axis keys and its rows.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<SweepRow>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let bad = |line: usize, message: String| Error::ScenarioInvalid {
        file: path.display().to_string(),
        line: Some(line),
        message,
    };
    let mut lines = text.lines();
    let head = cells(lines.next().unwrap_or(""));
    let axes = head.iter().position(|c| c == "seed").unwrap_or(head.len());
    let expected: Vec<&str> = ["seed", "status"].into_iter().chain(METRIC_COLUMNS).collect();
    if head.len() != axes + expected.len() || head[axes..] != expected[..] {
        return Err(bad(
            1,
            format!(
                "not a sweep.csv: the header must be the varied keys, then `{}`",
                expected.join(",")
            ),
        ));
    }
    let keys = head[..axes].to_vec();
    let rows = lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, line)| {
            let line_no = k + 2;
            let c = cells(line);
            let bad_cell = |what: &str| bad(line_no, format!("not a sweep.csv row ({what}): {line}"));
            if c.len() != head.len() {
                return Err(bad_cell(&format!("{} cells, the header has {}", c.len(), head.len())));
            }
            let number = |s: &str| -> Result<f64> {
                if s.is_empty() {
                    Ok(f64::NAN)
                } else {
                    s.parse().map_err(|_| bad_cell(s))
                }
            };
            let count = |s: &str| -> Result<usize> { s.parse().map_err(|_| bad_cell(s)) };
            let m = &c[axes + 2..];
            Ok(SweepRow {
                values: c[..axes].to_vec(),
                seed: c[axes].parse().map_err(|_| bad_cell(&c[axes]))?,
                status: c[axes + 1].clone(),
                metrics: RunMetrics {
                    max_final_containment_error_m: number(&m[0])?,
                    max_hull_entry_time_s: number(&m[1])?,
                    rms_image_error_px: number(&m[2])?,
                    lost_measurements: count(&m[3])?,
                    max_image_settling_time_s: number(&m[4])?,
                    min_marker_distance_m: number(&m[5])?,
                    path_crossings: count(&m[6])?,
                    control_effort: number(&m[7])?,
                    max_peak_torque_nm: number(&m[8])?,
                    torque_variation_nm: number(&m[9])?,
                    saturated_steps: count(&m[10])?,
                },
                wall_s: number(&m[11])?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((keys, rows))
}

/// Orders two cells as numbers where both are, else as text.
fn cell_order(a: &str, b: &str) -> std::cmp::Ordering {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.total_cmp(&y),
        _ => a.cmp(b),
    }
}

/// Joins shards: the same varied keys in every file; rows sorted by their
/// values, then seed; a point in two files is an error.
pub fn merge(inputs: &[(std::path::PathBuf, Vec<String>, Vec<SweepRow>)]) -> Result<(Vec<String>, Vec<SweepRow>)> {
    let Some((first_path, keys, _)) = inputs.first() else {
        return Ok((Vec::new(), Vec::new()));
    };
    let mut rows: Vec<SweepRow> = Vec::new();
    let mut origin: Vec<&Path> = Vec::new();
    for (path, file_keys, file_rows) in inputs {
        if file_keys != keys {
            return Err(Error::Unsupported(format!(
                "{}: varies {} but {} varies {}",
                path.display(),
                file_keys.join(", "),
                first_path.display(),
                keys.join(", ")
            )));
        }
        for r in file_rows {
            if let Some(k) = rows.iter().position(|o| o.values == r.values && o.seed == r.seed) {
                return Err(Error::Unsupported(format!(
                    "{}: {} seed {} is also in {}",
                    path.display(),
                    r.values.join(" "),
                    r.seed,
                    origin[k].display()
                )));
            }
            rows.push(r.clone());
            origin.push(path);
        }
    }
    rows.sort_by(|a, b| {
        a.values
            .iter()
            .zip(&b.values)
            .map(|(x, y)| cell_order(x, y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.seed.cmp(&b.seed))
    });
    Ok((keys.clone(), rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_through_the_csv_with_quoted_cells() {
        let keys = vec!["leader.L1.omega".to_string(), "render.extract".to_string()];
        let row = SweepRow {
            values: vec!["[0.3, 0.15]".into(), "\"gpu\"".into()],
            seed: 3,
            status: "F1 at t = 1 s: τ, not finite".into(),
            metrics: RunMetrics {
                max_final_containment_error_m: 0.001,
                max_hull_entry_time_s: f64::NAN,
                lost_measurements: 7,
                path_crossings: 2,
                ..RunMetrics::default()
            },
            wall_s: 1.5,
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.csv");
        std::fs::write(&path, to_csv(&keys, std::slice::from_ref(&row))).unwrap();
        let (read_keys, rows) = read_csv(&path).unwrap();
        assert_eq!(read_keys, keys);
        assert_eq!(rows.len(), 1);
        let back = &rows[0];
        assert_eq!((&back.values, back.seed, &back.status), (&row.values, 3, &row.status));
        assert!(back.metrics.max_hull_entry_time_s.is_nan());
        assert_eq!(back.metrics.lost_measurements, 7);
        std::fs::write(&path, "noise_kind,noise,seed\n").unwrap();
        assert!(read_csv(&path).unwrap_err().to_string().contains("not a sweep.csv"));
    }
}
