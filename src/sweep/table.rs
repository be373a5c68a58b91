//! sweep.csv: a column per varied key (named by the key), `seed`,
//! `status`, the metrics of [`METRICS`], `wall_s`; cells holding a comma or
//! a quote are quoted as RFC 4180 says. Read back for `sweep merge`, which
//! joins shards, by column name: a file written before a metric existed
//! reads with that metric empty.

use std::fmt::Write as _;
use std::path::Path;

use super::{METRICS, MetricKind, RunMetrics, SweepRow};
use crate::error::{Error, Result};

/// The column after the metrics: the run's wall time, s.
pub const WALL_COLUMN: &str = "wall_s";
/// The last column: how a crashed run's process died (empty otherwise).
/// Optional when read: files written before it existed have none.
pub const SIGNAL_COLUMN: &str = "signal";

/// A cell as RFC 4180 writes it: quoted where it holds a comma, a quote
/// or a newline.
pub(super) fn quoted(cell: &str) -> String {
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

/// Shortest representation that round-trips; NaN (no value) as an empty
/// cell.
pub(super) fn num(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { String::new() }
}

impl SweepRow {
    /// The row's line of sweep.csv, without its newline.
    pub(super) fn csv(&self) -> String {
        let mut cells: Vec<String> = self.values.iter().map(|v| quoted(v)).collect();
        cells.push(self.seed.to_string());
        cells.push(quoted(&self.status.replace('\n', " ")));
        for metric in METRICS {
            let v = (metric.get)(&self.metrics);
            cells.push(match metric.kind {
                MetricKind::Count if v.is_finite() => format!("{}", v as u64),
                _ => num(v),
            });
        }
        cells.push(num(self.wall_s));
        cells.push(quoted(&self.signal));
        cells.join(",")
    }
}

/// The header of a sweep over `keys`.
pub fn header(keys: &[String]) -> String {
    let mut cells: Vec<String> = keys.iter().map(|k| quoted(k)).collect();
    cells.push("seed".into());
    cells.push("status".into());
    cells.extend(METRICS.iter().map(|m| m.name.to_string()));
    cells.push(WALL_COLUMN.into());
    cells.push(SIGNAL_COLUMN.into());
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
    parse_csv(path, &text)
}

/// A sweep.csv's text (read from `path`, which errors name): its axis keys
/// and its rows.
pub(super) fn parse_csv(path: &Path, text: &str) -> Result<(Vec<String>, Vec<SweepRow>)> {
    let bad = |line: usize, message: String| Error::ScenarioInvalid {
        file: path.display().to_string(),
        line: Some(line),
        message,
    };
    let mut lines = text.lines();
    let head = cells(lines.next().unwrap_or(""));
    let not_a_sweep = |why: String| {
        bad(
            1,
            format!(
                "not a sweep.csv ({why}): the header must be the varied keys, then `seed,status`, then metric columns \
                 ({}), `{WALL_COLUMN}` and `{SIGNAL_COLUMN}`",
                METRICS.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
            ),
        )
    };
    let axes = head
        .iter()
        .position(|c| c == "seed")
        .ok_or_else(|| not_a_sweep("no `seed` column".into()))?;
    if head.get(axes + 1).map(String::as_str) != Some("status") {
        return Err(not_a_sweep("`status` must follow `seed`".into()));
    }
    // Each column after `status`: a metric (by index), the wall time or
    // the signal.
    enum Column {
        Metric(usize),
        Wall,
        Signal,
    }
    let mut columns: Vec<Column> = Vec::new();
    for name in &head[axes + 2..] {
        match METRICS.iter().position(|m| m.name == name) {
            Some(k) => columns.push(Column::Metric(k)),
            None if name == WALL_COLUMN => columns.push(Column::Wall),
            None if name == SIGNAL_COLUMN => columns.push(Column::Signal),
            None => return Err(not_a_sweep(format!("unknown column `{name}`"))),
        }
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
            let mut metrics = RunMetrics::default();
            let (mut wall_s, mut signal) = (f64::NAN, String::new());
            for (cell, column) in c[axes + 2..].iter().zip(&columns) {
                match column {
                    Column::Metric(k) => (METRICS[*k].set)(&mut metrics, number(cell)?),
                    Column::Wall => wall_s = number(cell)?,
                    Column::Signal => signal = cell.clone(),
                }
            }
            Ok(SweepRow {
                values: c[..axes].to_vec(),
                seed: c[axes].parse().map_err(|_| bad_cell(&c[axes]))?,
                status: c[axes + 1].clone(),
                metrics,
                wall_s,
                signal,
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
                max_steady_containment_rms_m: 0.002,
                lost_measurements: 7.0,
                path_crossings: 2.0,
                ..RunMetrics::default()
            },
            wall_s: 1.5,
            signal: "SIGSEGV".into(),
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
        for m in super::METRICS {
            let (a, b) = ((m.get)(&back.metrics), (m.get)(&row.metrics));
            assert!(a == b || (a.is_nan() && b.is_nan()), "{}: {a} vs {b}", m.name);
        }
        assert_eq!((back.wall_s, back.signal.as_str()), (1.5, "SIGSEGV"));
        std::fs::write(&path, "noise_kind,noise,seed\n").unwrap();
        assert!(read_csv(&path).unwrap_err().to_string().contains("not a sweep.csv"));
        std::fs::write(&path, "noise,seed,status,bogus\n").unwrap();
        assert!(
            read_csv(&path)
                .unwrap_err()
                .to_string()
                .contains("unknown column `bogus`")
        );
    }

    #[test]
    fn a_sweep_csv_from_before_a_metric_existed_reads_with_that_metric_empty() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.csv");
        std::fs::write(
            &path,
            "noise.centroid_sigma_px,seed,status,max_final_containment_error_m,lost_measurements,wall_s\n1,0,ok,0.002,3,4.5\n",
        )
        .unwrap();
        let (keys, rows) = read_csv(&path).unwrap();
        assert_eq!(keys, ["noise.centroid_sigma_px"]);
        assert_eq!(rows[0].metrics.max_final_containment_error_m, 0.002);
        assert_eq!(rows[0].metrics.lost_measurements, 3.0);
        assert!(rows[0].metrics.max_steady_containment_rms_m.is_nan());
        assert_eq!(rows[0].wall_s, 4.5);
    }
}
