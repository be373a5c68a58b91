//! `stereoservo sweep`: grids over any keys, shards that merge into the
//! whole sweep, and refused requests.

use crate::common::{stderr, stereoservo};

/// Rows without the wall-time column, which differs from run to run.
fn rows_without_wall_time(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let wall = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "wall_s")
        .expect("a wall_s column");
    text.lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(wall);
            f.join(",")
        })
        .collect()
}

#[test]
fn a_two_axis_sweep_writes_every_point_with_its_keys_as_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grid");
    let o = stereoservo(&[
        "sweep",
        "--measure",
        "analytic",
        "--vary",
        "noise.focal_scale=0.95,1.05",
        "--vary",
        "controller.between_frames=hold,\"predict\"",
        "--seeds",
        "2",
        "--duration",
        "1",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header[..4],
        ["noise.focal_scale", "controller.between_frames", "seed", "status"]
    );
    for metric in [
        "max_final_containment_error_m",
        "max_image_settling_time_s",
        "min_marker_distance_m",
        "path_crossings",
        "control_effort",
        "max_peak_torque_nm",
        "torque_variation_nm",
    ] {
        assert!(header.contains(&metric), "no {metric} column");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let points: Vec<[&str; 3]> = rows.iter().map(|r| [r[0], r[1], r[2]]).collect();
    assert_eq!(
        points,
        [
            ["0.95", "hold", "0"],
            ["0.95", "hold", "1"],
            ["0.95", "predict", "0"],
            ["0.95", "predict", "1"],
            ["1.05", "hold", "0"],
            ["1.05", "hold", "1"],
            ["1.05", "predict", "0"],
            ["1.05", "predict", "1"],
        ]
    );
    assert!(rows.iter().all(|r| r[3] == "ok"), "{text}");
    // A calibration error changes the result; the seed does not (analytic,
    // no noise).
    let containment = header
        .iter()
        .position(|c| *c == "max_final_containment_error_m")
        .unwrap();
    assert_eq!(rows[0][containment], rows[1][containment]);
    assert_ne!(rows[0][containment], rows[4][containment]);
    assert!(out.join("sweep.png").exists());
}

#[test]
fn a_bad_axis_is_refused_before_any_run_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad");
    for (vary, needle) in [
        ("noise.jitter=0,1", "unknown field `jitter`"),
        (
            "noise.latency_frames=0,2000",
            "`noise.latency_frames` must be at most 1000",
        ),
        ("noise.latency_frames", "expected KEY=V1,V2"),
    ] {
        let started = std::time::Instant::now();
        let o = stereoservo(&[
            "sweep",
            "--measure",
            "analytic",
            "--vary",
            vary,
            "--seeds",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{vary}: {err}");
        assert!(err.contains(needle) && err.contains("--vary"), "{vary}: {err}");
        assert!(started.elapsed().as_secs_f64() < 5.0, "a run started");
        assert!(!out.exists(), "{vary}: something was written");
    }
    let o = stereoservo(&[
        "sweep",
        "--measure",
        "analytic",
        "--vary",
        "dt=0.001",
        "--noise-px",
        "0",
        "--vary",
        "dt=0.002",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("`dt` is varied twice"), "{}", stderr(&o));
}

#[test]
fn sharded_sweeps_merge_into_the_whole_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let base = [
        "sweep",
        "--measure",
        "analytic",
        "--noise-px",
        "0,1,2",
        "--seeds",
        "2",
        "--duration",
        "2",
        "--quiet",
    ];
    let whole = stereoservo(&[&base[..], &["--out", d("whole").to_str().unwrap()]].concat());
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let o = stereoservo(&[&base[..], &["--shard", &shard, "--out", d("shards").to_str().unwrap()]].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let a = d("shards").join("sweep_shard_1_of_2.csv");
    let b = d("shards").join("sweep_shard_2_of_2.csv");
    assert_eq!(
        rows_without_wall_time(&a).len(),
        1 + 3,
        "shard 1 holds half of the 6 runs"
    );
    let o = stereoservo(&[
        "sweep",
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        d("merged").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        rows_without_wall_time(&d("merged").join("sweep.csv")),
        rows_without_wall_time(&d("whole").join("sweep.csv"))
    );
    assert!(d("merged").join("sweep.png").exists() && d("whole").join("sweep.png").exists());
    // The same shard twice is refused.
    let o = stereoservo(&[
        "sweep",
        "merge",
        a.to_str().unwrap(),
        a.to_str().unwrap(),
        "--out",
        d("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is also in"));
    // Shards of different sweeps are refused too.
    let other = d("other");
    let o = stereoservo(&[
        "sweep",
        "--measure",
        "analytic",
        "--vary",
        "noise.latency_frames=0",
        "--seeds",
        "1",
        "--duration",
        "0.1",
        "--quiet",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = stereoservo(&[
        "sweep",
        "merge",
        a.to_str().unwrap(),
        other.join("sweep.csv").to_str().unwrap(),
        "--out",
        d("bad2").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("varies noise.latency_frames"), "{}", stderr(&o));
}

#[test]
fn bad_sweep_requests_exit_2() {
    for args in [
        vec!["sweep", "--measure", "analytic", "--noise-px", "0,-1", "--seeds", "1"],
        vec!["sweep", "--measure", "analytic", "--noise-px", "0,1", "--seeds", "0"],
        vec!["sweep", "--measure", "analytic", "--noise-px", "0,1", "--shard", "3/2"],
        vec!["sweep", "--measure", "analytic", "--pixel-sigma", "0,4"],
        vec!["sweep", "--measure", "analytic"],
    ] {
        let o = stereoservo(&args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// A CSV as a header and rows of cells (no quoted cells in these files).
fn table(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
    (lines.next().unwrap(), lines.collect())
}

#[test]
fn the_summarys_interval_is_the_student_t_interval_of_the_points_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ci");
    let o = stereoservo(&[
        "sweep",
        "--measure",
        "analytic",
        "--noise-px",
        "0.5,2",
        "--seeds",
        "3",
        "--duration",
        "3",
        "--set",
        "metrics.window=[1.0]",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (head, rows) = table(&out.join("sweep.csv"));
    let (shead, points) = table(&out.join("sweep_summary.csv"));
    assert_eq!(shead[..2], ["noise.centroid_sigma_px", "n"]);
    assert_eq!(points.len(), 2);
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap_or_else(|| panic!("no {name}"));
    for metric in [
        "max_steady_containment_rms_m",
        "rms_steady_image_error_px",
        "control_effort",
    ] {
        for p in &points {
            let x: Vec<f64> = rows
                .iter()
                .filter(|r| r[0] == p[0])
                .map(|r| r[col(&head, metric)].parse().unwrap())
                .collect();
            assert_eq!(x.len(), 3);
            assert_eq!(p[1], "3");
            let mean = x.iter().sum::<f64>() / 3.0;
            let std = (x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 2.0).sqrt();
            // t(0.975, 2 degrees of freedom).
            let half = 4.302652729911275 * std / 3f64.sqrt();
            let cell = |stat: &str| -> f64 { p[col(&shead, &format!("{metric}_{stat}"))].parse().unwrap() };
            assert!(std > 0.0, "{metric}: the seeds differ under jitter");
            for (stat, want) in [
                ("mean", mean),
                ("std", std),
                ("ci95_low", mean - half),
                ("ci95_high", mean + half),
            ] {
                let got = cell(stat);
                // statrs's t quantile is good to about 1e-11.
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs(),
                    "{metric}_{stat} at {}: {got} vs {want}",
                    p[0]
                );
            }
        }
    }
    // Every numeric column of sweep.csv (the metrics and the wall time,
    // not the crashed runs' signal) has its four statistics.
    let metrics = &head[col(&head, "status") + 1..col(&head, "signal")];
    assert_eq!(shead.len(), 2 + 4 * metrics.len());
    // The figure is the means with their intervals.
    assert!(out.join("sweep.png").exists());
}

#[test]
fn a_killed_sweep_keeps_its_finished_runs_and_resume_completes_it_as_if_uninterrupted() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, killed) = (dir.path().join("whole"), dir.path().join("killed"));
    let args = |out: &std::path::Path, noise: &str| -> Vec<String> {
        [
            "sweep",
            "--noise-px",
            noise,
            "--seeds",
            "2",
            "--duration",
            "0.3",
            "--jobs",
            "1",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let run = |a: &[String]| stereoservo(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let o = run(&args(&whole, "0,1"));
    assert!(o.status.success(), "{}", stderr(&o));

    // Killed (SIGKILL) as soon as its first run's row has landed.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_stereoservo"))
        .args(args(&killed, "0,1"))
        .spawn()
        .unwrap();
    let csv = killed.join("sweep.csv");
    let rows = |text: &str| text.lines().skip(1).count();
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| rows(&t)) == 0 {
        assert!(started.elapsed().as_secs() < 120, "no row landed in two minutes");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "the sweep ended before it could be killed"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = std::fs::read_to_string(&csv).unwrap();
    assert!((1..4).contains(&rows(&kept)), "{kept}");
    assert!(kept.ends_with('\n'), "every row whole: {kept}");
    assert!(killed.join("sweep_spec.json").exists());

    // Resumed: the runs not yet done, and the rows of the whole sweep.
    let mut resume = args(&killed, "0,1");
    resume.push("--resume".into());
    let o = run(&resume);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        rows_without_wall_time(&csv),
        rows_without_wall_time(&whole.join("sweep.csv"))
    );
    assert!(killed.join("sweep_summary.csv").exists() && killed.join("sweep.png").exists());
    // Resuming a finished sweep runs nothing and changes no row.
    let o = run(&resume);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        rows_without_wall_time(&csv),
        rows_without_wall_time(&whole.join("sweep.csv"))
    );

    // Resuming with another grid is refused, naming what differs.
    let mut other = args(&killed, "0,2");
    other.push("--resume".into());
    let o = run(&other);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("holds another sweep")
            && err.contains("noise.centroid_sigma_px=0,2 now, --vary noise.centroid_sigma_px=0,1 then"),
        "{err}"
    );
}

#[test]
fn a_run_that_aborts_is_a_crashed_row_with_its_signal_and_the_others_are_as_without_it() {
    let dir = tempfile::tempdir().unwrap();
    let (plain, hooked) = (dir.path().join("plain"), dir.path().join("hooked"));
    let args = |out: &std::path::Path| {
        vec![
            "sweep".to_string(),
            "--measure".into(),
            "analytic".into(),
            "--noise-px".into(),
            "0,1".into(),
            "--seeds".into(),
            "2".into(),
            "--duration".into(),
            "1".into(),
            "--quiet".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let strs = |a: &[String]| a.iter().map(String::as_str).collect::<Vec<_>>().join("\u{1}");
    let o = stereoservo(&strs(&args(&plain)).split('\u{1}').collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    // paper's seed is 0: every run of seed 1 aborts, its retry too.
    let o = crate::common::stereoservo_with_env(
        &strs(&args(&hooked)).split('\u{1}').collect::<Vec<_>>(),
        &[("STEREOSERVO_TEST_ABORT_SEED", "1")],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("2 of 4 runs crashed") && err.contains("SIGABRT"), "{err}");
    let (head, rows) = table(&hooked.join("sweep.csv"));
    let (_, plain_rows) = table(&plain.join("sweep.csv"));
    let col = |name: &str| head.iter().position(|c| c == name).unwrap();
    let (seed, status, signal, wall) = (col("seed"), col("status"), col("signal"), col("wall_s"));
    assert_eq!(rows.len(), 4);
    for (row, plain_row) in rows.iter().zip(&plain_rows) {
        if row[seed] == "1" {
            assert_eq!((row[status].as_str(), row[signal].as_str()), ("crashed", "SIGABRT"));
        } else {
            let strip = |r: &[String]| {
                r.iter()
                    .enumerate()
                    .filter(|(i, _)| *i != wall)
                    .map(|(_, c)| c.clone())
                    .collect::<Vec<_>>()
            };
            assert_eq!(strip(row), strip(plain_row));
        }
    }
}
