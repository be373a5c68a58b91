//! The output directory: an earlier run is never mixed with a new one,
//! and an unwritable or full disk is a clear error.

use super::analytic_run;
use crate::common::{stderr, summary, write};

#[test]
fn an_earlier_run_is_refused_unless_forced_and_never_mixed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = |extra: &[&str]| analytic_run(&out, "0.3", &[&["--quiet"], extra].concat(), &[]);
    assert!(run(&[]).status.success());
    let first = std::fs::read(out.join("summary.json")).unwrap();
    std::fs::create_dir_all(out.join("frames")).unwrap();
    std::fs::write(out.join("frames/F1_left_000000.png"), b"stale").unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();

    let o = run(&["--seed", "7"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("already holds output of an earlier run") && err.contains("--force"),
        "{err}"
    );
    assert!(err.contains("summary.json") && err.contains("frames"), "{err}");
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        first,
        "the earlier run is untouched"
    );

    // Bad input with --force: refused before anything is removed.
    let o = run(&["--force", "--noise-px", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), first);

    let o = run(&["--force", "--seed", "7"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&out)["seed"], 7);
    assert!(!out.join("frames").exists(), "the earlier run's frames are gone");
    assert_eq!(
        std::fs::read(out.join("notes.txt")).unwrap(),
        b"mine",
        "what stereoservo did not write stays"
    );
}

#[test]
fn an_unwritable_output_directory_is_a_clear_error_with_exit_1() {
    // (Tests may run as root, which ignores permissions: a path through a
    // regular file cannot be created by anyone.)
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "a-file", "x");
    let out = file.join("out");
    let o = analytic_run(&out, "0.2", &["--quiet"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(out.to_str().unwrap()), "the directory is named: {err}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_a_clear_error_with_exit_1() {
    // The time series' temporary file is a link to /dev/full, where every
    // write fails with ENOSPC, as on a full disk.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("timeseries.csv.partial")).unwrap();
    let o = analytic_run(&out, "2", &["--no-mcap", "--quiet"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("timeseries.csv") && err.contains("No space left on device"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(summary(&out)["status"], "complete");
}

#[test]
fn a_killed_run_leaves_its_lock_is_refused_unless_forced_and_recovers_to_a_second_before_the_kill() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_stereoservo"))
        .args(["run", "--measure", "analytic", "--duration", "600", "--quiet", "--out"])
        .arg(&out)
        .spawn()
        .unwrap();
    // Killed (SIGKILL) once it writes.
    let started = std::time::Instant::now();
    while !out.join("timeseries.csv.partial").exists() {
        assert!(started.elapsed().as_secs() < 60, "the run wrote nothing in a minute");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    let lock = std::fs::read_to_string(out.join("run.lock")).unwrap();
    assert!(lock.starts_with(&format!("pid {}\n", child.id())), "{lock}");

    let o = analytic_run(&out, "0.3", &["--quiet"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(&format!("holds an interrupted run (process {}, started 20", child.id()))
            && err.contains("--force replaces it")
            && err.contains("stereoservo recover"),
        "{err}"
    );
    assert!(out.join("run.mcap.partial").exists(), "nothing removed without --force");

    // `recover` on a copy: a complete run.mcap to about a second before
    // the kill, the rows whole, the summary interrupted.
    let copy = dir.path().join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    for f in ["run.lock", "run.mcap.partial", "timeseries.csv.partial"] {
        std::fs::copy(out.join(f), copy.join(f)).unwrap();
    }
    let o = crate::common::stereoservo(&["recover", copy.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for gone in ["run.lock", "run.mcap.partial", "timeseries.csv.partial"] {
        assert!(!copy.join(gone).exists(), "{gone} left");
    }
    let s = summary(&copy);
    assert_eq!(s["status"], "interrupted");
    let last_row = s["recovered"]["last_row_t_s"].as_f64().unwrap();
    let csv = std::fs::read_to_string(copy.join("timeseries.csv")).unwrap();
    assert!(csv.ends_with('\n'));
    let columns = csv.lines().next().unwrap().split(',').count();
    assert!(csv.lines().all(|l| l.split(',').count() == columns), "every row whole");
    let bytes = std::fs::read(copy.join("run.mcap")).unwrap();
    // The strict reader: magic at both ends, every chunk whole.
    let (mut n, mut last, mut schemas) = (0usize, 0u64, std::collections::BTreeSet::new());
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        n += 1;
        last = last.max(m.log_time);
        if let Some(schema) = &m.channel.schema {
            schemas.insert(schema.name.clone());
        }
    }
    let last = last as f64 * 1e-9;
    assert_eq!(s["recovered"]["mcap_messages"].as_u64(), Some(n as u64));
    // The kill cut both about when it came: run.mcap at its last chunk
    // (one a simulated second), timeseries.csv at its buffer's end.
    assert!(
        (last - last_row).abs() < 1.1,
        "run.mcap to {last} s, the rows to {last_row} s"
    );
    assert!(
        schemas.contains("foxglove.FrameTransforms") && schemas.contains("foxglove.SceneUpdate"),
        "{schemas:?}"
    );

    let o = analytic_run(&out, "0.3", &["--quiet", "--force"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&out)["status"], "complete");
    for gone in ["run.lock", "run.mcap.partial", "timeseries.csv.partial"] {
        assert!(!out.join(gone).exists(), "{gone} left");
    }
    // A run's leftovers without a lock (an older version's) are replaced.
    std::fs::write(out.join("run.mcap.partial"), b"cut").unwrap();
    let o = analytic_run(&out, "0.3", &["--quiet", "--force"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
}
