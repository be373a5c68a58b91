//! Noise sweeps: one closed-loop run per (noise level, seed), in parallel
//! over the cores, one CSV row each; shards for cluster job arrays and a
//! merge that joins their CSVs.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::render::GpuContext;
use crate::rendered::Rendered;
use crate::scenario::{Override, Scenario};
use crate::sim::{self, Analytic, Discard, Measurement};

/// Which noise the sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseKind {
    /// Centroid jitter, px (`--noise-px`, `[noise] centroid_sigma_px`).
    CentroidPx,
    /// Image noise, grey levels (`--pixel-sigma`, `[noise] pixel_sigma`).
    PixelSigma,
}

impl NoiseKind {
    pub fn column(&self) -> &'static str {
        match self {
            NoiseKind::CentroidPx => "noise_px",
            NoiseKind::PixelSigma => "pixel_sigma",
        }
    }

    fn from_column(s: &str) -> Option<Self> {
        match s {
            "noise_px" => Some(NoiseKind::CentroidPx),
            "pixel_sigma" => Some(NoiseKind::PixelSigma),
            _ => None,
        }
    }

    /// The command-line flag of this kind.
    pub fn flag(&self) -> &'static str {
        match self {
            NoiseKind::CentroidPx => "--noise-px",
            NoiseKind::PixelSigma => "--pixel-sigma",
        }
    }

    /// The scenario key this kind sets.
    pub fn key(&self) -> &'static str {
        match self {
            NoiseKind::CentroidPx => "noise.centroid_sigma_px",
            NoiseKind::PixelSigma => "noise.pixel_sigma",
        }
    }
}

/// One run's results: a row of sweep.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    pub kind: NoiseKind,
    pub level: f64,
    pub seed: u64,
    /// Over followers, m (NaN when the run failed).
    pub max_final_containment_error_m: f64,
    /// Over followers, s; NaN if a follower ends outside the hull.
    pub max_hull_entry_time_s: f64,
    /// RMS over followers of the RMS image error of the run's second half, px.
    pub rms_image_error_px: f64,
    pub lost_measurements: usize,
    pub wall_s: f64,
    /// "ok", or the error that stopped the run.
    pub status: String,
}

pub const CSV_HEADER: &str = "noise_kind,noise,seed,max_final_containment_error_m,max_hull_entry_time_s,rms_image_error_px,lost_measurements,wall_s,status";

impl SweepRow {
    fn csv(&self) -> String {
        let num = |v: f64| if v.is_finite() { format!("{v}") } else { String::new() };
        format!(
            "{},{},{},{},{},{},{},{},{}",
            self.kind.column(),
            self.level,
            self.seed,
            num(self.max_final_containment_error_m),
            num(self.max_hull_entry_time_s),
            num(self.rms_image_error_px),
            self.lost_measurements,
            num(self.wall_s),
            self.status.replace([',', '\n'], ";")
        )
    }

    fn parse(line: &str, file: &Path, line_no: usize) -> Result<Self> {
        let bad = |what: &str| Error::ScenarioInvalid {
            file: file.display().to_string(),
            line: Some(line_no),
            message: format!("not a sweep.csv row ({what}): {line}"),
        };
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 9 {
            return Err(bad("expected 9 columns"));
        }
        let num = |s: &str| {
            if s.is_empty() {
                Ok(f64::NAN)
            } else {
                s.parse::<f64>().map_err(|_| bad(s))
            }
        };
        Ok(Self {
            kind: NoiseKind::from_column(f[0]).ok_or_else(|| bad(f[0]))?,
            level: num(f[1])?,
            seed: f[2].parse().map_err(|_| bad(f[2]))?,
            max_final_containment_error_m: num(f[3])?,
            max_hull_entry_time_s: num(f[4])?,
            rms_image_error_px: num(f[5])?,
            lost_measurements: f[6].parse().map_err(|_| bad(f[6]))?,
            wall_s: num(f[7])?,
            status: f[8].to_string(),
        })
    }
}

/// The grid of a sweep and which slice of it to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    pub kind: NoiseKind,
    pub levels: Vec<f64>,
    /// Seeds scenario.seed, scenario.seed + 1, … (this many).
    pub seeds: u64,
    /// `Some((i, n))`: run only grid entries k with k mod n = i − 1.
    pub shard: Option<(usize, usize)>,
    pub rendered: bool,
    /// Worker threads.
    pub jobs: usize,
}

impl SweepSpec {
    /// The (level, seed) pairs this shard runs, level-major.
    pub fn grid(&self, base_seed: u64) -> Vec<(f64, u64)> {
        let all = self
            .levels
            .iter()
            .flat_map(|&l| (0..self.seeds).map(move |k| (l, base_seed + k)));
        match self.shard {
            Some((i, n)) => all
                .enumerate()
                .filter(|(k, _)| k % n == i - 1)
                .map(|(_, g)| g)
                .collect(),
            None => all.collect(),
        }
    }
}

fn one_run(scenario: &Scenario, spec: &SweepSpec, level: f64, seed: u64) -> SweepRow {
    let started = std::time::Instant::now();
    let result = (|| {
        let seed_value = i64::try_from(seed).map_err(|_| Error::ScenarioInvalid {
            file: "--seeds".into(),
            line: None,
            message: format!("seed {seed} is beyond TOML's 64-bit signed integers"),
        })?;
        let sc = scenario.with_overrides(&[
            Override::flag("--seeds", "seed", seed_value),
            Override::flag(spec.kind.flag(), spec.kind.key(), level),
        ])?;
        let mut m: Box<dyn Measurement> = if spec.rendered {
            // A context per run: runs on parallel threads sharing one
            // device wait for each other (docs/design.md §6).
            crate::render::check_distinct_colours(&sc)?;
            Box::new(Rendered::new(Arc::new(GpuContext::new()?), &sc)?)
        } else {
            Box::new(Analytic::new(sc.seed()))
        };
        sim::run(&sc, m.as_mut(), &mut Discard)
    })();
    let wall_s = started.elapsed().as_secs_f64();
    let mut row = SweepRow {
        kind: spec.kind,
        level,
        seed,
        max_final_containment_error_m: f64::NAN,
        max_hull_entry_time_s: f64::NAN,
        rms_image_error_px: f64::NAN,
        lost_measurements: 0,
        wall_s,
        status: "ok".into(),
    };
    match result {
        Ok(r) => {
            let f = &r.followers;
            row.max_final_containment_error_m = f.iter().map(|x| x.final_containment_error_m).fold(0.0, f64::max);
            row.max_hull_entry_time_s =
                f.iter()
                    .map(|x| x.hull_entry_time_s.unwrap_or(f64::NAN))
                    .fold(
                        0.0,
                        |a: f64, b| if a.is_nan() || b.is_nan() { f64::NAN } else { a.max(b) },
                    );
            row.rms_image_error_px =
                (f.iter().map(|x| x.rms_image_error_last_half_px.powi(2)).sum::<f64>() / f.len() as f64).sqrt();
            row.lost_measurements = f.iter().map(|x| x.lost_measurements).sum();
        }
        Err(e) => row.status = e.to_string(),
    }
    row
}

/// Runs the sweep's grid on `spec.jobs` threads; rows in grid order.
/// `progress` is called after each run with (done, total, row).
pub fn run_sweep(
    scenario: &Scenario,
    spec: &SweepSpec,
    progress: &(dyn Fn(usize, usize, &SweepRow) + Sync),
) -> Vec<SweepRow> {
    let grid = spec.grid(scenario.seed());
    let total = grid.len();
    let next = Mutex::new(0usize);
    let rows: Mutex<Vec<Option<SweepRow>>> = Mutex::new(vec![None; total]);
    let done = Mutex::new(0usize);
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
                        *n - 1
                    };
                    let (level, seed) = grid[k];
                    let row = one_run(scenario, spec, level, seed);
                    let count = {
                        let mut d = done.lock().unwrap_or_else(|p| p.into_inner());
                        *d += 1;
                        *d
                    };
                    progress(count, total, &row);
                    rows.lock().unwrap_or_else(|p| p.into_inner())[k] = Some(row);
                }
            });
        }
    });
    rows.into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|r| r.expect("every grid entry ran"))
        .collect()
}

/// sweep.csv text for `rows`.
pub fn to_csv(rows: &[SweepRow]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let _ = writeln!(s, "{}", r.csv());
    }
    s
}

/// Reads a sweep.csv (with its header).
pub fn read_csv(path: &Path) -> Result<Vec<SweepRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines();
    if lines.next() != Some(CSV_HEADER) {
        return Err(Error::ScenarioInvalid {
            file: path.display().to_string(),
            line: Some(1),
            message: format!("not a sweep.csv: the header must be `{CSV_HEADER}`"),
        });
    }
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| SweepRow::parse(l, path, k + 2))
        .collect()
}

/// Joins shards: rows sorted by (noise, seed); a (noise, seed) pair in two
/// files is an error, and so is a mix of noise kinds.
pub fn merge(inputs: &[(std::path::PathBuf, Vec<SweepRow>)]) -> Result<Vec<SweepRow>> {
    let mut rows: Vec<SweepRow> = Vec::new();
    let mut origin: Vec<&Path> = Vec::new();
    for (path, file_rows) in inputs {
        for r in file_rows {
            if let Some(first) = rows.first()
                && first.kind != r.kind
            {
                return Err(Error::Unsupported(format!(
                    "{}: noise kind {} does not match {} in {}",
                    path.display(),
                    r.kind.column(),
                    first.kind.column(),
                    origin[0].display()
                )));
            }
            if let Some(k) = rows.iter().position(|o| o.level == r.level && o.seed == r.seed) {
                return Err(Error::Unsupported(format!(
                    "{}: noise {} seed {} is also in {}",
                    path.display(),
                    r.level,
                    r.seed,
                    origin[k].display()
                )));
            }
            rows.push(r.clone());
            origin.push(path);
        }
    }
    rows.sort_by(|a, b| a.level.total_cmp(&b.level).then(a.seed.cmp(&b.seed)));
    Ok(rows)
}

/// sweep.png: median and spread of the final containment error and the
/// hull entry time against the noise level.
pub fn plot(path: &Path, rows: &[SweepRow]) -> Result<()> {
    use crate::record::plots::{Panel, Spread, spread_figure};
    let mut levels: Vec<f64> = rows.iter().map(|r| r.level).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let spreads = |value: &dyn Fn(&SweepRow) -> f64| -> Vec<Spread> {
        levels
            .iter()
            .map(|&l| {
                let mut values: Vec<f64> = rows.iter().filter(|r| r.level == l).map(value).collect();
                values.sort_by(f64::total_cmp);
                let finite: Vec<f64> = values.iter().cloned().filter(|v| v.is_finite()).collect();
                let median = if finite.is_empty() {
                    f64::NAN
                } else if finite.len() % 2 == 1 {
                    finite[finite.len() / 2]
                } else {
                    0.5 * (finite[finite.len() / 2 - 1] + finite[finite.len() / 2])
                };
                Spread {
                    level: l,
                    median,
                    min: finite.first().copied().unwrap_or(f64::NAN),
                    max: finite.last().copied().unwrap_or(f64::NAN),
                    values,
                }
            })
            .collect()
    };
    let containment = spreads(&|r| r.max_final_containment_error_m * 1e3);
    let entry = spreads(&|r| r.max_hull_entry_time_s);
    let x_label = match rows.first().map(|r| r.kind) {
        Some(NoiseKind::PixelSigma) => "image noise σ (grey levels)",
        _ => "centroid jitter σ (px)",
    };
    spread_figure(
        path,
        x_label,
        &[
            Panel {
                title: "final containment error (worst follower)",
                y_label: "error (mm)",
                spreads: &containment,
            },
            Panel {
                title: "hull entry time (last follower)",
                y_label: "time (s)",
                spreads: &entry,
            },
        ],
    )
}
