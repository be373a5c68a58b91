//! Each grid point's statistics over its seeds: sweep_summary.csv, one row
//! per point — the varied keys, `n` (its runs), and for every numeric
//! metric M of sweep.csv `M_mean`, `M_std` (sample standard deviation,
//! n − 1 in the denominator) and the 95 % confidence interval of the mean,
//! `M_ci95_low`, `M_ci95_high` = mean ∓ t₀.₉₇₅,ₙ₋₁ · std / √n (Student's t
//! over the seeds, which are independent draws of the noise).
//!
//! A metric that is missing in any run of a point (the run failed, or the
//! value does not exist for it: a follower that never settled) has empty
//! statistics there: a mean over the runs that went well would describe
//! only those. One run gives a mean and no spread.

use std::fmt::Write as _;

use statrs::distribution::{ContinuousCDF, StudentsT};

use super::table::{WALL_COLUMN, num, quoted};
use super::{METRICS, SweepRow};

/// One metric's statistics over a point's runs (NaN: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricStats {
    pub mean: f64,
    /// The sample standard deviation.
    pub std: f64,
    /// The 95 % Student-t interval of the mean.
    pub ci95: [f64; 2],
}

impl MetricStats {
    /// The statistics' names, the suffixes of sweep_summary.csv's columns
    /// (`M_mean`, …), in the order of [`MetricStats::values`].
    pub const NAMES: [&'static str; 4] = ["mean", "std", "ci95_low", "ci95_high"];

    /// The statistics in the order of [`MetricStats::NAMES`].
    pub fn values(&self) -> [f64; 4] {
        [self.mean, self.std, self.ci95[0], self.ci95[1]]
    }

    /// The statistics of `values`, NaN throughout if any is missing.
    pub fn of(values: &[f64]) -> Self {
        let none = Self {
            mean: f64::NAN,
            std: f64::NAN,
            ci95: [f64::NAN; 2],
        };
        let n = values.len();
        if n == 0 || values.iter().any(|v| !v.is_finite()) {
            return none;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Self { mean, ..none };
        }
        let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
        let std = var.sqrt();
        let half = t_975(n - 1) * std / (n as f64).sqrt();
        Self {
            mean,
            std,
            ci95: [mean - half, mean + half],
        }
    }
}

/// The 97.5th percentile of Student's t with `dof` degrees of freedom:
/// the half-width of a two-sided 95 % interval in standard errors
/// (12.706 for one, 4.303 for two, 1.960 in the limit).
pub fn t_975(dof: usize) -> f64 {
    StudentsT::new(0.0, 1.0, dof as f64)
        .expect("a positive number of degrees of freedom")
        .inverse_cdf(0.975)
}

/// One grid point and its statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct PointSummary {
    /// The value of each axis.
    pub values: Vec<String>,
    /// Its runs (seeds).
    pub n: usize,
    /// One per column of [`summary_columns`]: the metrics of [`METRICS`],
    /// then the wall time.
    pub metrics: Vec<MetricStats>,
}

impl PointSummary {
    /// The statistics of the metric named `name`.
    pub fn get(&self, name: &str) -> Option<&MetricStats> {
        summary_columns().position(|c| c == name).map(|k| &self.metrics[k])
    }
}

/// The numeric columns of sweep.csv the summary takes statistics of.
pub fn summary_columns() -> impl Iterator<Item = &'static str> {
    METRICS.iter().map(|m| m.name).chain([WALL_COLUMN])
}

/// Every point of `rows` (in order of first appearance) with its
/// statistics over its seeds.
pub fn summarise(rows: &[SweepRow]) -> Vec<PointSummary> {
    let mut points: Vec<(Vec<String>, Vec<&SweepRow>)> = Vec::new();
    for row in rows {
        match points.iter_mut().find(|(values, _)| *values == row.values) {
            Some((_, runs)) => runs.push(row),
            None => points.push((row.values.clone(), vec![row])),
        }
    }
    points
        .into_iter()
        .map(|(values, runs)| {
            let column =
                |get: &dyn Fn(&SweepRow) -> f64| MetricStats::of(&runs.iter().map(|r| get(r)).collect::<Vec<_>>());
            let mut metrics: Vec<MetricStats> = METRICS.iter().map(|m| column(&|r| (m.get)(&r.metrics))).collect();
            metrics.push(column(&|r| r.wall_s));
            PointSummary {
                values,
                n: runs.len(),
                metrics,
            }
        })
        .collect()
}

/// sweep_summary.csv text for the points of a sweep over the axes `keys`.
pub fn summary_csv(keys: &[String], points: &[PointSummary]) -> String {
    let mut header: Vec<String> = keys.iter().map(|k| quoted(k)).collect();
    header.push("n".into());
    for name in summary_columns() {
        for stat in MetricStats::NAMES {
            header.push(format!("{name}_{stat}"));
        }
    }
    let mut s = header.join(",");
    s.push('\n');
    for p in points {
        let mut cells: Vec<String> = p.values.iter().map(|v| quoted(v)).collect();
        cells.push(p.n.to_string());
        for m in &p.metrics {
            cells.extend(m.values().map(num));
        }
        let _ = writeln!(s, "{}", cells.join(","));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::RunMetrics;

    #[test]
    fn student_t_quantiles_are_the_tabulated_ones() {
        for (dof, t) in [(1, 12.706204736), (2, 4.302652730), (9, 2.262157163), (1000, 1.962339)] {
            assert!((t_975(dof) - t).abs() < 1e-6, "dof {dof}: {}", t_975(dof));
        }
    }

    #[test]
    fn an_interval_is_the_mean_plus_minus_t_times_the_standard_error() {
        let s = MetricStats::of(&[1.0, 2.0, 4.0]);
        let mean = 7.0 / 3.0;
        let std =
            (((1.0 - mean) * (1.0f64 - mean) + (2.0 - mean) * (2.0 - mean) + (4.0 - mean) * (4.0 - mean)) / 2.0).sqrt();
        assert!((s.mean - mean).abs() < 1e-15 && (s.std - std).abs() < 1e-15);
        let half = 4.302652729911275 * std / 3f64.sqrt();
        assert!((s.ci95[0] - (mean - half)).abs() < 1e-9 && (s.ci95[1] - (mean + half)).abs() < 1e-9);
        let one = MetricStats::of(&[5.0]);
        assert_eq!(one.mean, 5.0);
        assert!(one.std.is_nan() && one.ci95[0].is_nan());
        assert!(
            MetricStats::of(&[1.0, f64::NAN]).mean.is_nan(),
            "a missing value empties the point"
        );
    }

    #[test]
    fn points_gather_their_seeds_in_order_of_first_appearance() {
        let row = |v: &str, seed: u64, rms: f64| SweepRow {
            values: vec![v.into()],
            seed,
            status: "ok".into(),
            metrics: RunMetrics {
                max_steady_containment_rms_m: rms,
                ..RunMetrics::default()
            },
            wall_s: 1.0,
            signal: String::new(),
        };
        let rows = [row("b", 0, 1.0), row("a", 0, 5.0), row("b", 1, 3.0)];
        let points = summarise(&rows);
        assert_eq!(points.len(), 2);
        assert_eq!((points[0].values[0].as_str(), points[0].n), ("b", 2));
        assert_eq!(points[0].get("max_steady_containment_rms_m").unwrap().mean, 2.0);
        assert_eq!(points[1].get("wall_s").unwrap().mean, 1.0);
        let csv = summary_csv(&["k".into()], &points);
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        assert_eq!(&header[..3], ["k", "n", "max_steady_containment_rms_m_mean"]);
        assert_eq!(header.len(), 2 + 4 * (METRICS.len() + 1));
    }
}
