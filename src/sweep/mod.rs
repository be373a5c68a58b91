//! Sweeps: one closed-loop run per point of a grid — the product of axes,
//! each a scenario key and the values it takes, times seeds — in parallel
//! over the cores, one CSV row each ([`table`]); shards for cluster job
//! arrays and a merge that joins their CSVs; each point's statistics over
//! its seeds with Student-t intervals ([`stats`], sweep_summary.csv); a
//! figure of them ([`plot`]).

mod journal;
mod plot;
mod stats;
mod table;

use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::render::GpuContext;
use crate::rendered::Rendered;
use crate::scenario::{Override, Scenario, plain_value};
use crate::sim::{self, Analytic, Discard, Measurement, RunReport};

pub use journal::{RowLog, StartedWith, SweepFiles};
pub use plot::plot;
pub use stats::{MetricStats, PointSummary, summarise, summary_columns, summary_csv};
pub use table::{SIGNAL_COLUMN, WALL_COLUMN, merge, read_csv, to_csv};

/// One axis of a sweep: a dotted scenario key and the values it takes, as
/// TOML literals (`--vary noise.latency_frames=0,1,2`).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

impl Axis {
    /// `KEY=V1,V2,…`: the values split at the commas that are outside
    /// brackets, braces and quotes (`leader.L1.omega=[0.3,0.1],[0.2,0.1]`).
    pub fn parse(arg: &str) -> Result<Axis> {
        let bad = |message: String| Error::ScenarioInvalid {
            file: format!("--vary {arg}"),
            line: None,
            message,
        };
        let (key, list) = arg
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=V1,V2,…, e.g. noise.latency_frames=0,1,2".into()))?;
        let values = split_values(list);
        if values.iter().any(|v| v.is_empty()) {
            return Err(bad("an empty value in the list".into()));
        }
        Ok(Axis {
            key: key.trim().into(),
            values,
        })
    }
}

/// Comma-separated values, commas inside `[]`, `{}` or quotes kept.
fn split_values(list: &str) -> Vec<String> {
    let (mut out, mut current, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None::<char>);
    for c in list.chars() {
        match (c, quote) {
            ('"' | '\'', None) => quote = Some(c),
            (q, Some(open)) if q == open => quote = None,
            ('[' | '{', None) => depth += 1,
            (']' | '}', None) => depth -= 1,
            (',', None) if depth == 0 => {
                out.push(current.trim().to_string());
                current.clear();
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    out.push(current.trim().to_string());
    out
}

/// Declares [`RunMetrics`] and [`METRICS`] from one list, so that a
/// metric's field, column name and kind are written once.
macro_rules! run_metrics {
    ($( $(#[doc = $doc:literal])* $field:ident: $kind:ident, )*) => {
        /// What is measured of one run: the columns of sweep.csv after the
        /// axes, the seed and the status (NaN where a run has no value: it
        /// failed, or a follower never settled, say).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct RunMetrics {
            $( $(#[doc = $doc])* pub $field: f64, )*
        }

        impl Default for RunMetrics {
            /// NaN everywhere: a run that did not finish.
            fn default() -> Self {
                Self { $( $field: f64::NAN, )* }
            }
        }

        /// Every metric column of sweep.csv, in order.
        pub const METRICS: &[Metric] = &[
            $( Metric { name: stringify!($field), kind: MetricKind::$kind, get: |m| m.$field, set: |m, v| m.$field = v }, )*
        ];
    };
}

/// Whether a metric is a count (written as an integer) or a measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MetricKind {
    Measure,
    Count,
}

/// One metric column: its name in sweep.csv and how to read and set it.
#[derive(Clone, Copy)]
pub struct Metric {
    pub name: &'static str,
    pub kind: MetricKind,
    pub get: fn(&RunMetrics) -> f64,
    pub set: fn(&mut RunMetrics, f64),
}

impl std::fmt::Debug for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Metric({})", self.name)
    }
}

run_metrics! {
    /// The worst follower's RMS of the true containment error over the
    /// scenario's window (`[metrics] window`), m.
    max_steady_containment_rms_m: Measure,
    /// The worst follower's 95th percentile of it, m.
    max_steady_containment_p95_m: Measure,
    /// The worst follower's largest value of it, m.
    max_steady_containment_max_m: Measure,
    /// The least fraction of the window any follower spent in the hull.
    min_steady_time_in_hull: Measure,
    /// RMS over followers of their RMS true image error over the window, px.
    rms_steady_image_error_px: Measure,
    /// RMS over followers of their RMS measured image error over the
    /// window, px.
    rms_steady_measured_image_error_px: Measure,
    /// Over followers, at the end of the run, m.
    max_final_containment_error_m: Measure,
    /// Over followers, s; NaN if a follower ends outside the hull.
    max_hull_entry_time_s: Measure,
    /// RMS over followers of the RMS measured image error of the run's
    /// second half (its control steps), px.
    rms_image_error_px: Measure,
    lost_measurements: Count,
    /// Over followers, s; NaN if a follower's true ‖e‖ is not below 1 px
    /// at the end.
    max_image_settling_time_s: Measure,
    /// The closest any two markers came, m.
    min_marker_distance_m: Measure,
    path_crossings: Count,
    /// Σ over followers of ∫ ‖τ‖² dt, N²·m²·s.
    control_effort: Measure,
    /// Over followers and joints, N·m.
    max_peak_torque_nm: Measure,
    /// Σ over followers of the torque's total variation, N·m.
    torque_variation_nm: Measure,
    /// Σ over followers of the control steps the actuators' limits cut.
    saturated_steps: Count,
}

impl RunMetrics {
    pub fn of(report: &RunReport) -> Self {
        let f = &report.followers;
        // The worst follower's, NaN where any follower has none.
        let worst = |value: &dyn Fn(&sim::FollowerReport) -> Option<f64>, pick: fn(f64, f64) -> f64, start: f64| {
            f.iter().map(|x| value(x).unwrap_or(f64::NAN)).fold(start, |a: f64, b| {
                if a.is_nan() || b.is_nan() { f64::NAN } else { pick(a, b) }
            })
        };
        let rms_over_followers = |value: &dyn Fn(&sim::FollowerReport) -> Option<f64>| {
            (f.iter().map(|x| value(x).unwrap_or(f64::NAN).powi(2)).sum::<f64>() / f.len() as f64).sqrt()
        };
        let steady = |x: &sim::FollowerReport| x.steady;
        RunMetrics {
            max_steady_containment_rms_m: worst(&|x| steady(x).containment_rms_m, f64::max, 0.0),
            max_steady_containment_p95_m: worst(&|x| steady(x).containment_p95_m, f64::max, 0.0),
            max_steady_containment_max_m: worst(&|x| steady(x).containment_max_m, f64::max, 0.0),
            min_steady_time_in_hull: worst(&|x| steady(x).time_in_hull, f64::min, 1.0),
            rms_steady_image_error_px: rms_over_followers(&|x| steady(x).image_error_rms_px),
            rms_steady_measured_image_error_px: rms_over_followers(&|x| steady(x).measured_image_error_rms_px),
            max_final_containment_error_m: f.iter().map(|x| x.final_containment_error_m).fold(0.0, f64::max),
            max_hull_entry_time_s: worst(&|x| x.hull_entry_time_s, f64::max, 0.0),
            rms_image_error_px: rms_over_followers(&|x| Some(x.rms_image_error_last_half_px)),
            lost_measurements: f.iter().map(|x| x.lost_measurements).sum::<usize>() as f64,
            max_image_settling_time_s: worst(&|x| x.image_settling_time_s, f64::max, 0.0),
            min_marker_distance_m: report.min_marker_distance.as_ref().map_or(f64::NAN, |m| m.distance_m),
            path_crossings: report.path_crossings as f64,
            control_effort: f.iter().map(|x| x.control_effort).sum(),
            max_peak_torque_nm: f.iter().map(|x| x.peak_torque_nm).fold(0.0, f64::max),
            torque_variation_nm: f.iter().map(|x| x.torque_variation_nm).sum(),
            saturated_steps: f.iter().map(|x| x.saturated_steps).sum::<usize>() as f64,
        }
    }
}

/// One run's results: a row of sweep.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// The value of each axis, as the row's cells hold it (a string
    /// without its quotes).
    pub values: Vec<String>,
    pub seed: u64,
    /// "ok", the error that stopped the run, or "crashed" (the process
    /// that ran it died: [`SweepRow::signal`] says how).
    pub status: String,
    pub metrics: RunMetrics,
    pub wall_s: f64,
    /// How a crashed run's process died: the signal's name (`SIGABRT`,
    /// `SIGSEGV`, `SIGKILL` for an out-of-memory kill) or `exit N`; empty
    /// otherwise.
    pub signal: String,
}

/// One point of the grid: a value per axis and a seed.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPoint {
    pub values: Vec<String>,
    pub seed: u64,
}

/// The grid of a sweep and which slice of it to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    pub axes: Vec<Axis>,
    /// Seeds scenario.seed, scenario.seed + 1, … (this many).
    pub seeds: u64,
    /// `Some((i, n))`: run only grid entries k with k mod n = i − 1.
    pub shard: Option<(usize, usize)>,
    pub rendered: bool,
    /// Worker threads.
    pub jobs: usize,
}

impl SweepSpec {
    /// The points this shard runs: the product of the axes, the first
    /// outermost, then the seeds.
    pub fn grid(&self, base_seed: u64) -> Vec<GridPoint> {
        let mut points: Vec<Vec<String>> = vec![Vec::new()];
        for axis in &self.axes {
            points = points
                .into_iter()
                .flat_map(|p| {
                    axis.values.iter().map(move |v| {
                        let mut q = p.clone();
                        q.push(v.clone());
                        q
                    })
                })
                .collect();
        }
        let all = points.into_iter().flat_map(|values| {
            (0..self.seeds).map(move |k| GridPoint {
                values: values.clone(),
                seed: base_seed + k,
            })
        });
        match self.shard {
            Some((i, n)) => all
                .enumerate()
                .filter(|(k, _)| k % n == i - 1)
                .map(|(_, g)| g)
                .collect(),
            None => all.collect(),
        }
    }

    /// The scenario of one grid point: its values and its seed set.
    pub fn scenario_at(&self, scenario: &Scenario, point: &GridPoint) -> Result<Scenario> {
        let seed = i64::try_from(point.seed).map_err(|_| Error::ScenarioInvalid {
            file: "--seeds".into(),
            line: None,
            message: format!("seed {} is beyond TOML's 64-bit signed integers", point.seed),
        })?;
        let mut overrides = vec![Override::flag("--seeds", "seed", seed)];
        for (axis, value) in self.axes.iter().zip(&point.values) {
            overrides.push(Override {
                key: axis.key.clone(),
                value: value.clone(),
                origin: format!("--vary {}={value}", axis.key),
            });
        }
        scenario.with_overrides(&overrides)
    }

    /// Every point's scenario, validated before anything runs: a bad key
    /// or value is refused with the point that shows it.
    pub fn check(&self, scenario: &Scenario) -> Result<Vec<Scenario>> {
        let scenarios: Vec<Scenario> = self
            .grid(scenario.seed())
            .iter()
            .map(|p| self.scenario_at(scenario, p))
            .collect::<Result<_>>()?;
        if !self.rendered && scenarios.iter().any(|sc| sc.noise().touches_pixels()) {
            return Err(Error::Unsupported(
                "[noise] pixel_sigma, full_well and exposure_s act on rendered images: use --measure rendered".into(),
            ));
        }
        Ok(scenarios)
    }
}

/// One run of a sweep in this process: its status ("ok" or the error that
/// stopped it) and its metrics.
pub fn run_point(sc: &Scenario, rendered: bool) -> (String, RunMetrics) {
    let result = (|| {
        let mut m: Box<dyn Measurement> = if rendered {
            // A context per run: runs on parallel threads sharing one
            // device wait for each other (docs/design.md §6).
            crate::render::check_distinct_colours(sc)?;
            Box::new(Rendered::new(Arc::new(GpuContext::new()?), sc)?)
        } else {
            Box::new(Analytic::new(sc.seed()))
        };
        sim::run(sc, m.as_mut(), &mut Discard)
    })();
    match result {
        Ok(r) => ("ok".to_string(), RunMetrics::of(&r)),
        Err(e) => (e.to_string(), RunMetrics::default()),
    }
}

/// The row of `point` with a run's status and metrics.
pub fn row_of(point: &GridPoint, status: String, metrics: RunMetrics, wall_s: f64, signal: String) -> SweepRow {
    SweepRow {
        values: point.values.iter().map(|v| plain_value(v)).collect(),
        seed: point.seed,
        status,
        metrics,
        wall_s,
        signal,
    }
}

fn one_run(sc: &Scenario, spec: &SweepSpec, point: &GridPoint) -> SweepRow {
    let started = std::time::Instant::now();
    let (status, metrics) = run_point(sc, spec.rendered);
    row_of(point, status, metrics, started.elapsed().as_secs_f64(), String::new())
}

/// A run's status and metrics as a worker process hands them back: a
/// sweep.csv over no keys, of one row.
pub fn point_csv(seed: u64, status: &str, metrics: &RunMetrics) -> String {
    to_csv(
        &[],
        &[SweepRow {
            values: Vec::new(),
            seed,
            status: status.to_string(),
            metrics: *metrics,
            wall_s: f64::NAN,
            signal: String::new(),
        }],
    )
}

/// [`point_csv`] read back: the status and metrics.
pub fn read_point_csv(text: &str) -> Result<(String, RunMetrics)> {
    let (_, rows) = table::parse_csv(std::path::Path::new("a worker's output"), text)?;
    match rows.into_iter().next() {
        Some(row) => Ok((row.status, row.metrics)),
        None => Err(Error::Unsupported("a worker's output held no row".into())),
    }
}

/// Runs the sweep's grid on `spec.jobs` threads; rows in grid order.
/// Every point is validated first ([`SweepSpec::check`]). `progress` is
/// called after each run with (done, total, row).
pub fn run_sweep(
    scenario: &Scenario,
    spec: &SweepSpec,
    progress: &(dyn Fn(usize, usize, &SweepRow) + Sync),
) -> Result<Vec<SweepRow>> {
    run_sweep_except(scenario, spec, &[], progress)
}

/// As [`run_sweep`], but for the grid points that `done` (rows of an
/// earlier, interrupted run of the same sweep) already holds: those rows
/// are kept and only the others run. Rows in grid order; `progress`
/// counts only the runs made.
pub fn run_sweep_except(
    scenario: &Scenario,
    spec: &SweepSpec,
    done: &[SweepRow],
    progress: &(dyn Fn(usize, usize, &SweepRow) + Sync),
) -> Result<Vec<SweepRow>> {
    run_sweep_with(scenario, spec, done, &|sc, point| one_run(sc, spec, point), progress)
}

/// As [`run_sweep_except`], each run made by `runner` (given the point's
/// scenario and the point): the command line runs each in a process of
/// its own, so a crash loses that run alone.
pub fn run_sweep_with(
    scenario: &Scenario,
    spec: &SweepSpec,
    done: &[SweepRow],
    runner: &(dyn Fn(&Scenario, &GridPoint) -> SweepRow + Sync),
    progress: &(dyn Fn(usize, usize, &SweepRow) + Sync),
) -> Result<Vec<SweepRow>> {
    let grid = spec.grid(scenario.seed());
    let scenarios = spec.check(scenario)?;
    let plain = |p: &GridPoint| p.values.iter().map(|v| plain_value(v)).collect::<Vec<_>>();
    let mut rows: Vec<Option<SweepRow>> = grid
        .iter()
        .map(|p| {
            let values = plain(p);
            done.iter().find(|r| r.seed == p.seed && r.values == values).cloned()
        })
        .collect();
    let todo: Vec<usize> = (0..grid.len()).filter(|&k| rows[k].is_none()).collect();
    let total = todo.len();
    let next = Mutex::new(0usize);
    let ran: Mutex<Vec<(usize, SweepRow)>> = Mutex::new(Vec::with_capacity(total));
    std::thread::scope(|scope| {
        for _ in 0..spec.jobs.clamp(1, total.max(1)) {
            scope.spawn(|| {
                loop {
                    let k = {
                        let mut n = next.lock().unwrap_or_else(|p| p.into_inner());
                        if *n >= total {
                            break;
                        }
                        *n += 1;
                        todo[*n - 1]
                    };
                    let row = runner(&scenarios[k], &grid[k]);
                    let mut ran = ran.lock().unwrap_or_else(|p| p.into_inner());
                    progress(ran.len() + 1, total, &row);
                    ran.push((k, row));
                }
            });
        }
    });
    for (k, row) in ran.into_inner().unwrap_or_else(|p| p.into_inner()) {
        rows[k] = Some(row);
    }
    Ok(rows.into_iter().map(|r| r.expect("every grid entry ran")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_split_at_top_level_commas_only() {
        let axis = Axis::parse("leader.L1.omega=[0.3, 0.15],[0.2,0.1], \"a,b\" ,gpu").unwrap();
        assert_eq!(axis.key, "leader.L1.omega");
        assert_eq!(axis.values, ["[0.3, 0.15]", "[0.2,0.1]", "\"a,b\"", "gpu"]);
        assert!(Axis::parse("noise.latency_frames").is_err());
        assert!(Axis::parse("noise.latency_frames=1,,2").is_err());
    }

    #[test]
    fn the_grid_is_the_product_of_the_axes_then_the_seeds() {
        let spec = SweepSpec {
            axes: vec![Axis::parse("a=1,2").unwrap(), Axis::parse("b=x,y,z").unwrap()],
            seeds: 2,
            shard: None,
            rendered: false,
            jobs: 1,
        };
        let grid = spec.grid(10);
        assert_eq!(grid.len(), 12);
        assert_eq!(grid[0].values, ["1", "x"]);
        assert_eq!(
            (grid[1].values.clone(), grid[1].seed),
            (vec!["1".into(), "x".into()], 11)
        );
        assert_eq!(grid[2].values, ["1", "y"]);
        assert_eq!(grid[11].values, ["2", "z"]);
        let shard = SweepSpec {
            shard: Some((2, 3)),
            ..spec.clone()
        };
        let mine: Vec<_> = shard.grid(10);
        assert_eq!(mine.len(), 4);
        assert_eq!(mine[0], grid[1]);
    }
}
