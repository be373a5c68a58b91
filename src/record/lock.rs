//! A run's claim on its output directory: `run.lock` holds the process id
//! and start time of the run writing there, and goes when the run ends,
//! however it ends but killed. So a later run into the directory can tell
//! a run still writing (refused) from one that was killed (its `.partial`
//! outputs are what it left: refused without `--force`, which replaces
//! them, where before every later run failed on them).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The lock's name in the output directory.
pub const LOCK_NAME: &str = "run.lock";

/// Held while a run writes into a directory; removed when dropped.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

/// A lock file's contents: the process and when it started (UTC).
fn read_lock(path: &Path) -> Option<(u32, String)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut pid = None;
    let mut started = String::from("at an unknown time");
    for line in text.lines() {
        if let Some(p) = line.strip_prefix("pid ") {
            pid = p.trim().parse().ok();
        } else if let Some(s) = line.strip_prefix("started ") {
            started = s.trim().to_string();
        }
    }
    Some((pid?, started))
}

/// Whether process `pid` runs (Linux's /proc; elsewhere taken as gone). A
/// zombie (killed, not yet reaped by its parent) does not.
pub(super) fn alive(pid: u32) -> bool {
    // /proc/PID/stat: "PID (comm) S …", S the state; the comm may hold
    // spaces and parentheses, so the state follows the last ')'.
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        let state = stat.rsplit_once(')').map(|(_, rest)| rest.trim_start().chars().next());
        !matches!(state, Some(Some('Z' | 'X')) | None)
    })
}

/// A time as `YYYY-MM-DDTHH:MM:SSZ` from seconds since the Unix epoch
/// (Hinnant's civil-from-days).
fn utc(secs: u64) -> String {
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

impl RunLock {
    /// Claims `dir` for a run whose outputs are the names `owns` accepts.
    /// Refused (exit 2) while another process holds it; refused without
    /// `force` where a killed run left its lock, and with `force` the lock
    /// and that run's `.partial` outputs are removed. Finished outputs of an earlier run
    /// are [`super::prepare_output_dir`]'s to refuse or replace.
    pub fn acquire(dir: &Path, owns: &dyn Fn(&str) -> bool, force: bool) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let path = dir.join(LOCK_NAME);
        let held = read_lock(&path);
        if let Some((pid, _)) = &held
            && *pid != std::process::id()
            && alive(*pid)
        {
            return Err(Error::OutputInUse {
                dir: dir.to_path_buf(),
                process: *pid,
            });
        }
        // What a killed run was writing: `name.partial`, `stem.partial.ext`.
        let mut partials = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
            let entry = entry.map_err(|e| Error::io(dir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let finished = name.replacen(".partial", "", 1);
            if name != finished && owns(&finished) {
                partials.push(entry.path());
            }
        }
        // Without a lock, `.partial` files are an older version's leftovers:
        // the writers replace them.
        if held.is_some() || path.exists() {
            if !force {
                return Err(Error::InterruptedRun {
                    dir: dir.to_path_buf(),
                    process: held.as_ref().map(|(pid, _)| *pid),
                    started: held.map(|(_, s)| s),
                });
            }
            for p in &partials {
                std::fs::remove_file(p).map_err(|e| Error::io(p, e))?;
            }
        }
        let started = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let text = format!("pid {}\nstarted {}\n", std::process::id(), utc(started));
        super::write_atomic(&path, |w| w.write_all(text.as_bytes()))?;
        Ok(Self { path })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_is_the_civil_date() {
        assert_eq!(utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc(1_798_000_000), "2026-12-23T04:26:40Z");
    }

    #[test]
    fn a_killed_runs_lock_and_partials_are_refused_without_force_and_replaced_with_it() {
        let dir = tempfile::tempdir().unwrap();
        let owns = |n: &str| n == "run.mcap" || n == "timeseries.csv";
        // A process id no process has (above Linux's pid_max).
        std::fs::write(
            dir.path().join(LOCK_NAME),
            "pid 4999999\nstarted 2026-12-22T05:00:00Z\n",
        )
        .unwrap();
        std::fs::write(dir.path().join("run.mcap.partial"), "cut").unwrap();
        let err = RunLock::acquire(dir.path(), &owns, false).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        assert!(
            err.to_string()
                .contains("holds an interrupted run (process 4999999, started 2026-12-22T05:00:00Z)"),
            "{err}"
        );
        let lock = RunLock::acquire(dir.path(), &owns, true).unwrap();
        assert!(!dir.path().join("run.mcap.partial").exists());
        let text = std::fs::read_to_string(dir.path().join(LOCK_NAME)).unwrap();
        assert!(text.starts_with(&format!("pid {}\n", std::process::id())), "{text}");
        drop(lock);
        assert!(!dir.path().join(LOCK_NAME).exists());
        // A lock whose process is alive (this one's parent) is refused even
        // with force.
        let parent = std::os::unix::process::parent_id();
        std::fs::write(dir.path().join(LOCK_NAME), format!("pid {parent}\n")).unwrap();
        let err = RunLock::acquire(dir.path(), &owns, true).unwrap_err();
        assert!(err.to_string().contains(&format!("process {parent}")), "{err}");
    }
}
