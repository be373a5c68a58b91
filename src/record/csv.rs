//! timeseries.csv: one row per camera frame.
//!
//! Columns: `t`, then for each follower `F_q1, F_q2` (rad), `F_dq1, F_dq2`
//! (rad/s), `F_tau1, F_tau2` (N·m), `F_x, F_y` (tip, m), `F_e_x1, F_e_y,
//! F_e_sigma` (e = m_d − m as measured, px), `F_sigma` (σ of the target
//! point, px), `F_containment_error` (m), `F_true_e_x1, F_true_e_y,
//! F_true_e_sigma` (e from the true markers through the true cameras, px)
//! and the diagnostics of the follower's law
//! (`smc_integral`: `F_integral_s1, F_integral_s2`, rad); where the
//! scenario names an estimator, for each of the follower's neighbours N
//! `F_est_N_x, _y, _z, _vx, _vy, _vz` (its estimate, world, m and m/s)
//! and `F_true_N_x, … _vz` (its truth); then for each leader `L_x, L_y`
//! (tip, m).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::{Sample, SampleSink};

/// Streams samples into `timeseries.csv.partial`; [`TimeseriesCsv::finish`]
/// renames it to its final name.
pub struct TimeseriesCsv {
    path: PathBuf,
    tmp: PathBuf,
    out: BufWriter<File>,
}

impl TimeseriesCsv {
    pub fn create(path: &Path, scenario: &Scenario) -> Result<Self> {
        let tmp = super::partial_path(path);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{}", columns(scenario).join(",")).map_err(|e| Error::io(&tmp, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            out,
        })
    }

    /// Flushes and gives the file its final name.
    pub fn finish(self) -> Result<()> {
        let Self { path, tmp, out } = self;
        let file = out.into_inner().map_err(|e| Error::io(&tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))
    }
}

impl SampleSink for TimeseriesCsv {
    fn sample(&mut self, s: &Sample) -> Result<()> {
        let values = row(s);
        let mut line = String::with_capacity(24 * values.len());
        for (k, v) in values.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            line.push_str(&fmt(*v));
        }
        writeln!(self.out, "{line}").map_err(|e| Error::io(&self.tmp, e))
    }
}

/// The columns of timeseries.csv for `scenario` (the module's doc).
pub fn columns(scenario: &Scenario) -> Vec<String> {
    let mut header = vec!["t".to_string()];
    for f in scenario.followers() {
        for col in [
            "q1",
            "q2",
            "dq1",
            "dq2",
            "tau1",
            "tau2",
            "x",
            "y",
            "e_x1",
            "e_y",
            "e_sigma",
            "sigma",
            "containment_error",
            "true_e_x1",
            "true_e_y",
            "true_e_sigma",
        ] {
            header.push(format!("{}_{col}", f.id));
        }
        for name in f.law.diagnostic_names() {
            header.push(format!("{}_{name}", f.id));
        }
    }
    if scenario.logs_estimates() {
        // After every follower's columns, so that a run that logs no
        // estimates has the columns it always had, in their places.
        for (i, f) in scenario.followers().iter().enumerate() {
            for (j, _) in scenario.graph().neighbours(i) {
                let n = scenario.robot_id(j);
                for kind in ["est", "true"] {
                    for c in ["x", "y", "z", "vx", "vy", "vz"] {
                        header.push(format!("{}_{kind}_{n}_{c}", f.id));
                    }
                }
            }
        }
    }
    for l in scenario.leaders() {
        header.push(format!("{}_x", l.id));
        header.push(format!("{}_y", l.id));
    }
    header
}

/// One row of timeseries.csv, in [`columns`]' order (NaN where the CSV
/// has an empty cell).
pub fn row(s: &Sample) -> Vec<f64> {
    let mut row = Vec::with_capacity(1 + 19 * s.followers.len() + 2 * s.leader_tips.len());
    row.push(s.t);
    for f in s.followers {
        row.extend([
            f.q[0],
            f.q[1],
            f.qdot[0],
            f.qdot[1],
            f.tau[0],
            f.tau[1],
            f.tip[0],
            f.tip[1],
            f.e[0],
            f.e[1],
            f.e[2],
            f.m[2],
            f.containment_error,
            f.true_e[0],
            f.true_e[1],
            f.true_e[2],
        ]);
        row.extend(f.diagnostics.iter().copied());
    }
    for f in s.followers {
        for e in &f.estimates {
            row.extend(e.position.iter().chain(e.velocity.iter()).copied());
            row.extend(e.true_position.iter().chain(e.true_velocity.iter()).copied());
        }
    }
    for p in s.leader_tips {
        row.extend([p[0], p[1]]);
    }
    row.iter_mut().for_each(|v| {
        if !v.is_finite() {
            *v = f64::NAN;
        }
    });
    row
}

/// The time series in memory, as timeseries.csv holds it: what a run
/// hands back to a caller that writes no files (the Python package).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timeseries {
    pub columns: Vec<String>,
    /// One row per camera frame, in `columns`' order.
    pub rows: Vec<Vec<f64>>,
}

impl Timeseries {
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            columns: columns(scenario),
            rows: Vec::new(),
        }
    }

    /// The column `name`, one value per row.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

impl SampleSink for Timeseries {
    fn sample(&mut self, s: &Sample) -> Result<()> {
        self.rows.push(row(s));
        Ok(())
    }
}

/// Shortest representation that round-trips; NaN as an empty cell.
fn fmt(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { String::new() }
}
