//! A sweep that a kill does not lose: what it was started with is written
//! beside its CSV when it starts (`sweep_spec.json`), and every finished
//! run's row is appended to the CSV, flushed and synced, as it lands; so a
//! kill loses at most the runs in flight, and `sweep --resume` runs only
//! the points and seeds the CSV does not hold yet.

use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::table::{header, parse_csv};
use super::{SweepRow, SweepSpec};
use crate::error::{Error, Result};
use crate::scenario::Scenario;

/// What a sweep was started with: two sweeps with the same are the same
/// sweep, whose rows may be joined.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartedWith {
    /// The scenario's TOML with every override applied (`--set`,
    /// `--duration`; its seed is the first seed).
    pub scenario: String,
    /// Each axis: its key and its values as given.
    pub axes: Vec<(String, Vec<String>)>,
    /// Seeds per point.
    pub seeds: u64,
    /// `--measure rendered` (else analytic).
    pub rendered: bool,
    /// `--shard i/n`.
    pub shard: Option<(usize, usize)>,
}

impl StartedWith {
    pub fn of(scenario: &Scenario, spec: &SweepSpec) -> Self {
        Self {
            scenario: scenario.to_toml().to_string(),
            axes: spec.axes.iter().map(|a| (a.key.clone(), a.values.clone())).collect(),
            seeds: spec.seeds,
            rendered: spec.rendered,
            shard: spec.shard,
        }
    }

    /// How `self` differs from `earlier`, each difference in a few words
    /// (empty: the same sweep).
    pub fn differences(&self, earlier: &Self) -> Vec<String> {
        let mut out = Vec::new();
        let axes = |a: &[(String, Vec<String>)]| {
            a.iter()
                .map(|(k, v)| format!("--vary {k}={}", v.join(",")))
                .collect::<Vec<_>>()
                .join(" ")
        };
        if self.axes != earlier.axes {
            out.push(format!(
                "the grid is {} now, {} then",
                axes(&self.axes),
                axes(&earlier.axes)
            ));
        }
        if self.seeds != earlier.seeds {
            out.push(format!("--seeds {} now, {} then", self.seeds, earlier.seeds));
        }
        if self.rendered != earlier.rendered {
            let measure = |r: bool| if r { "rendered" } else { "analytic" };
            out.push(format!(
                "--measure {} now, {} then",
                measure(self.rendered),
                measure(earlier.rendered)
            ));
        }
        if self.shard != earlier.shard {
            let shard = |s: Option<(usize, usize)>| s.map_or("none".to_string(), |(i, n)| format!("{i}/{n}"));
            out.push(format!(
                "--shard {} now, {} then",
                shard(self.shard),
                shard(earlier.shard)
            ));
        }
        if self.scenario != earlier.scenario {
            let (now, then): (Vec<&str>, Vec<&str>) =
                (self.scenario.lines().collect(), earlier.scenario.lines().collect());
            let k = (0..now.len().max(then.len()))
                .find(|&k| now.get(k) != then.get(k))
                .unwrap_or(0);
            let line = |l: Option<&&str>| l.map_or("(none)".to_string(), |l| format!("`{}`", l.trim()));
            out.push(format!(
                "the scenario differs from its line {}: {} now, {} then",
                k + 1,
                line(now.get(k)),
                line(then.get(k))
            ));
        }
        out
    }

    /// Written atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a spec serialises");
        crate::record::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }

    /// Read back from `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| Error::ScenarioInvalid {
            file: path.display().to_string(),
            line: Some(e.line()),
            message: format!("not a sweep's spec ({e}): pass --force to start the sweep afresh"),
        })
    }
}

/// A sweep.csv that rows are appended to as they land.
pub struct RowLog {
    path: PathBuf,
    file: Mutex<File>,
}

impl RowLog {
    /// A new CSV at `path` with the header of a sweep over `keys`, synced.
    pub fn create(path: &Path, keys: &[String]) -> Result<Self> {
        let io = |e| Error::io(path, e);
        let mut file = File::create(path).map_err(io)?;
        writeln!(file, "{}", header(keys)).map_err(io)?;
        file.sync_all().map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            file: Mutex::new(file),
        })
    }

    /// The CSV at `path` reopened to go on appending, with the rows it
    /// holds. A last line without its newline (a row cut by a kill or a
    /// power loss mid-write) is cut off: that run is run again. Refused
    /// where the file varies other keys than `keys`.
    pub fn reopen(path: &Path, keys: &[String]) -> Result<(Self, Vec<SweepRow>)> {
        let io = |e| Error::io(path, e);
        let mut text = std::fs::read_to_string(path).map_err(io)?;
        if !text.ends_with('\n') {
            text.truncate(text.rfind('\n').map_or(0, |k| k + 1));
            let file = OpenOptions::new().write(true).open(path).map_err(io)?;
            file.set_len(text.len() as u64).map_err(io)?;
            file.sync_all().map_err(io)?;
        }
        if text.is_empty() {
            return Ok((Self::create(path, keys)?, Vec::new()));
        }
        let (file_keys, rows) = parse_csv(path, &text)?;
        if file_keys != keys {
            return Err(Error::SweepDiffers {
                dir: path.to_path_buf(),
                differences: vec![format!(
                    "it varies {} where this sweep varies {}",
                    file_keys.join(", "),
                    keys.join(", ")
                )],
            });
        }
        let file = OpenOptions::new().append(true).open(path).map_err(io)?;
        Ok((
            Self {
                path: path.to_path_buf(),
                file: Mutex::new(file),
            },
            rows,
        ))
    }

    /// Appends a finished run's row, flushed and synced to the disk: one
    /// write, so a kill leaves the line whole or absent.
    pub fn append(&self, row: &SweepRow) -> Result<()> {
        let line = format!("{}\n", row.csv());
        let mut file = self.file.lock().unwrap_or_else(|p| p.into_inner());
        file.write_all(line.as_bytes())
            .and_then(|()| file.sync_data())
            .map_err(|e| Error::io(&self.path, e))
    }
}

/// A sweep's files in its output directory, `NAME.csv` (rows appended as
/// they land), `NAME_spec.json`, and at the end `NAME_summary.csv` and
/// `NAME.png`: what the command line and Python's executor sweeps write.
pub struct SweepFiles {
    out: PathBuf,
    name: String,
    keys: Vec<String>,
    log: RowLog,
}

impl SweepFiles {
    /// The files of the sweep `started` (over `keys`) in `out`, named
    /// `name`, and the rows they already hold. With `resume` and a spec
    /// there, the sweep there goes on (refused, naming what differs, if it
    /// is another); else a new sweep, refusing or (`force`) replacing an
    /// earlier one's files as [`crate::record::prepare_output_dir`] does.
    pub fn open(
        out: &Path,
        name: &str,
        keys: &[String],
        started: &StartedWith,
        resume: bool,
        force: bool,
    ) -> Result<(Self, Vec<SweepRow>)> {
        let file = |suffix: &str| out.join(format!("{name}{suffix}"));
        let (csv, spec) = (file(".csv"), file("_spec.json"));
        let (log, done) = if resume && spec.exists() {
            let differences = started.differences(&StartedWith::read(&spec)?);
            if !differences.is_empty() {
                return Err(Error::SweepDiffers {
                    dir: out.to_path_buf(),
                    differences,
                });
            }
            if csv.exists() {
                RowLog::reopen(&csv, keys)?
            } else {
                (RowLog::create(&csv, keys)?, Vec::new())
            }
        } else {
            let mine = [".csv", "_summary.csv", ".png", "_spec.json"].map(|s| format!("{name}{s}"));
            crate::record::prepare_output_dir(out, &|n| mine.iter().any(|m| m == n), force)?;
            started.write(&spec)?;
            (RowLog::create(&csv, keys)?, Vec::new())
        };
        Ok((
            Self {
                out: out.to_path_buf(),
                name: name.to_string(),
                keys: keys.to_vec(),
                log,
            },
            done,
        ))
    }

    /// The CSV, whose rows land as runs finish.
    pub fn csv_path(&self) -> PathBuf {
        self.out.join(format!("{}.csv", self.name))
    }

    /// A finished run's row, appended and synced.
    pub fn append(&self, row: &SweepRow) -> Result<()> {
        self.log.append(row)
    }

    /// The sweep's end: the CSV again, whole and in grid order (as an
    /// uninterrupted sweep's), the per-point statistics and the figure.
    pub fn finish(&self, rows: &[SweepRow]) -> Result<()> {
        let path = |suffix: &str| self.out.join(format!("{}{suffix}", self.name));
        let csv = super::to_csv(&self.keys, rows);
        crate::record::write_atomic(&path(".csv"), |w| w.write_all(csv.as_bytes()))?;
        let summary = super::summary_csv(&self.keys, &super::summarise(rows));
        crate::record::write_atomic(&path("_summary.csv"), |w| w.write_all(summary.as_bytes()))?;
        super::plot(&path(".png"), &self.keys, rows)
    }
}
