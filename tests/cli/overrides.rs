//! `--set KEY=VALUE` on `run`, `render`, `check` and `sweep`, and the
//! shorthand flags that stand for it: the same run as the edited file, and
//! a bad key or value refused with exit 2 naming it.

use crate::common::{self, PAPER, replaced, stderr, stereoservo, write};

/// timeseries.csv of a 1 s analytic run with `args`.
fn series(dir: &std::path::Path, name: &str, args: &[&str]) -> String {
    let out = dir.join(name);
    let mut all = vec![
        "run",
        "--measure",
        "analytic",
        "--no-mcap",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let o = stereoservo(&all);
    assert!(o.status.success(), "{name}: {}", stderr(&o));
    std::fs::read_to_string(out.join("timeseries.csv")).unwrap()
}

#[test]
fn a_set_runs_exactly_what_the_edited_file_runs_and_shorthands_are_sets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let edited = replaced(
        &replaced(PAPER, "centroid_sigma_px = 0.0", "centroid_sigma_px = 0.5"),
        "duration = 20.0",
        "duration = 1.0",
    );
    let file = write(d, "edited.toml", &edited);
    let by_file = series(d, "file", &["--scenario", file.to_str().unwrap()]);
    let by_set = series(
        d,
        "set",
        &["--set", "noise.centroid_sigma_px=0.5", "--set", "duration=1"],
    );
    let by_flags = series(d, "flags", &["--noise-px", "0.5", "--duration", "1"]);
    assert!(by_file.lines().count() == 102, "{} rows", by_file.lines().count());
    assert_eq!(by_set, by_file);
    assert_eq!(by_flags, by_file);
    // Applied in order, after the shorthands: the last word wins.
    let last = series(
        d,
        "last",
        &[
            "--duration",
            "3",
            "--noise-px",
            "2",
            "--set",
            "noise.centroid_sigma_px=0.5",
            "--set",
            "duration=2",
            "--set",
            "duration=1",
        ],
    );
    assert_eq!(last, by_file);
}

#[test]
fn a_bad_key_or_value_is_refused_with_exit_2_naming_it_on_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    for (args, needles) in [
        (
            vec!["check", "--set", "noise.latency_frames=2000"],
            vec![
                "--set noise.latency_frames=2000",
                "`noise.latency_frames` must be at most 1000",
            ],
        ),
        (
            vec!["run", "--measure", "analytic", "--out", out, "--set", "noise.jitter=1"],
            vec!["--set noise.jitter=1", "unknown field `jitter`"],
        ),
        (
            vec!["render", "--out", out, "--set", "camera.width=[1, 2]"],
            vec!["--set camera.width=[1, 2]", "invalid type"],
        ),
        (
            vec![
                "sweep",
                "--noise-px",
                "0",
                "--seeds",
                "1",
                "--out",
                out,
                "--set",
                "leader.L7.omega=[0, 0]",
            ],
            vec!["no [[leader]] entry `L7`", "L1, L2, L3"],
        ),
        (
            vec!["check", "--set", "controller.kv"],
            vec!["--set controller.kv", "expected KEY=VALUE"],
        ),
        (vec!["check", "--set", "camera.width=[1"], vec!["not a TOML value"]),
        (
            vec!["run", "--measure", "analytic", "--out", out, "--duration", "1.0005"],
            vec!["--duration 1.0005", "whole number of `dt` steps"],
        ),
    ] {
        let o = stereoservo(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} missing from {err}");
        }
    }
    assert!(!dir.path().join("out").exists(), "a refused command writes nothing");
}

#[test]
fn render_takes_set_like_the_file() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let o = stereoservo(&[
        "render",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "camera.width=320",
        "--set",
        "render.overview_width=400",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = stereoservo::record::png::read_png(&out.join("F1_left.png")).unwrap();
    assert_eq!((img.width, img.height), (320, 640));
    let overview = stereoservo::record::png::read_png(&out.join("overview.png")).unwrap();
    assert_eq!((overview.width, overview.height), (400, 800));
}
