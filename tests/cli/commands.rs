//! The command line: outputs of `run`, `check`, and every refused input
//! with its exit code 2 and a message that names the problem.

use crate::common::{self, PAPER, refused, stderr, stereoservo};

/// paper.toml with the first `from` replaced by `to`.
fn replaced(from: &str, to: &str) -> String {
    common::replaced(PAPER, from, to)
}

#[test]
fn run_writes_the_summary_contract_and_the_time_series() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = stereoservo(&[
        "run",
        "--measure",
        "analytic",
        "--duration",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "measure",
        "seed",
        "duration_s",
        "adapter",
        "followers",
        "max_final_containment_error_m",
        "max_hull_entry_time_s",
        "timing",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["scenario"], "paper");
    assert_eq!(summary["measure"], "analytic");
    assert_eq!(summary["duration_s"], 2.0);
    assert!(summary["adapter"].is_null());
    let followers = summary["followers"].as_array().unwrap();
    assert_eq!(followers.len(), 4);
    for key in [
        "id",
        "final_position",
        "containment_target",
        "final_containment_error_m",
        "hull_entry_time_s",
        "final_image_error_px",
        "max_image_error_px",
        "final_sigma_px",
        "lost_measurements",
    ] {
        assert!(followers[0].get(key).is_some(), "follower entry lacks {key}");
    }
    for key in ["wall_s", "control_steps", "frames_rendered", "realtime_factor"] {
        assert!(summary["timing"].get(key).is_some(), "timing lacks {key}");
    }
    assert_eq!(summary["timing"]["control_steps"], 2000);

    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t",
        "F1_q1",
        "F1_dq2",
        "F1_tau1",
        "F1_x",
        "F1_e_sigma",
        "F1_sigma",
        "F4_containment_error",
        "L3_y",
    ] {
        assert!(header.contains(&col), "timeseries.csv lacks {col}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 201, "one row per camera frame, t = 0 … 2 s");
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    assert!(!out.join("timeseries.csv.partial").exists());

    // The paper's figures, PNG and SVG, and `plot` redraws them.
    let figures = [
        "fig4_trajectories",
        "fig5_positions",
        "fig6_pseudo_depth",
        "fig7_image_errors",
        "fig8_torques",
    ];
    for f in figures {
        for ext in ["png", "svg"] {
            let path = out.join("plots").join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&path).map(|m| m.len() > 1000).unwrap_or(false),
                "{} missing",
                path.display()
            );
        }
    }
    // Figures are drawn under temporary names and renamed: nothing else is left.
    assert_eq!(std::fs::read_dir(out.join("plots")).unwrap().count(), 2 * figures.len());
    std::fs::remove_dir_all(out.join("plots")).unwrap();
    let o = stereoservo(&["plot", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("plots/fig7_image_errors.svg").exists());
}

#[test]
fn same_seed_gives_the_same_time_series() {
    let dir = tempfile::tempdir().unwrap();
    let mut series = Vec::new();
    for k in 0..2 {
        let out = dir.path().join(format!("o{k}"));
        let o = stereoservo(&[
            "run",
            "--duration",
            "1",
            "--noise-px",
            "0.5",
            "--seed",
            "3",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        series.push(std::fs::read(out.join("timeseries.csv")).unwrap());
    }
    assert_eq!(series[0], series[1]);
}

#[test]
fn check_prints_the_containment_weights() {
    let o = stereoservo(&["check"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("0.63636") && text.contains("0.72727"), "{text}");
    assert!(text.contains("Lemma 1"));
}

#[test]
fn syntax_errors_name_the_file_line_and_column() {
    refused(
        &replaced("duration = 20.0", "duration = = 20.0"),
        &["line 5, column 12"],
    );
}

#[test]
fn unknown_keys_are_refused_with_their_line() {
    refused(
        &replaced("focal_px = 400.0", "focal = 400.0"),
        &["unknown field `focal`", "line 16"],
    );
    refused(&replaced("[marker]", "[markers]"), &["unknown field `markers`"]);
}

#[test]
fn duplicate_ids_are_refused() {
    refused(&replaced("id = \"F2\"", "id = \"F1\""), &["duplicate id `F1`"]);
}

#[test]
fn a_follower_without_a_leader_path_is_refused() {
    // Remove L3 → F4: F3 and F4 then only see each other and F2… which
    // still reaches L2; so cut F2–F3 as well.
    let text = replaced("[[edge]]\nfrom = \"L3\"\nto = \"F4\"\n", "")
        .replacen("[[edge]]\nfrom = \"F3\"\nto = \"F2\"\n", "", 1)
        .replacen("[[edge]]\nfrom = \"F2\"\nto = \"F3\"\n", "", 1);
    refused(&text, &["follower F3 has no directed path from any leader", "Lemma 1"]);
}

#[test]
fn graph_errors_name_the_edge() {
    refused(
        &replaced("from = \"L1\"\nto = \"F1\"", "from = \"L1\"\nto = \"F9\""),
        &["edge 1 (L1 → F9)", "unknown id `F9`"],
    );
    refused(
        &replaced("from = \"L1\"\nto = \"F1\"", "from = \"F1\"\nto = \"L1\""),
        &["edge 1 (F1 → L1)", "leaders observe no one"],
    );
    refused(
        &replaced("from = \"L1\"\nto = \"F1\"", "from = \"F1\"\nto = \"F1\""),
        &["edge 1 (F1 → F1)", "cannot observe itself"],
    );
    refused(
        &replaced(
            "from = \"L1\"\nto = \"F1\"",
            "from = \"L1\"\nto = \"F1\"\nweight = -1.0",
        ),
        &["edge 1", "weight"],
    );
    refused(
        &replaced("from = \"L2\"\nto = \"F2\"", "from = \"L1\"\nto = \"F1\""),
        &["edge 2 (L1 → F1)", "repeats edge 1"],
    );
}

#[test]
fn non_positive_time_steps_and_durations_are_refused() {
    refused(&replaced("dt = 0.001", "dt = 0.0"), &["`dt` must be > 0"]);
    refused(&replaced("dt = 0.001", "dt = -0.001"), &["`dt` must be > 0"]);
    refused(
        &replaced("duration = 20.0", "duration = 0.0"),
        &["`duration` must be > 0"],
    );
}

#[test]
fn nan_and_infinity_are_refused_anywhere() {
    refused(
        &replaced("viscous = 0.5", "viscous = nan"),
        &["`plant.viscous` must be a finite number"],
    );
    refused(
        &replaced("kv = 50.0", "kv = inf"),
        &["`controller.kv` must be a finite number"],
    );
    refused(
        &replaced("tip0 = [0.36, 0.23]", "tip0 = [nan, 0.23]"),
        &["follower F1: tip0"],
    );
    refused(
        &replaced("base = [1.26, 0.38]", "base = [1.26, -inf]"),
        &["leader L1: base"],
    );
}

#[test]
fn an_unreachable_leader_tip_is_refused() {
    refused(
        &replaced("tip0 = [0.66, 0.38]", "tip0 = [-0.66, 0.38]"),
        &["leader L1", "outside the arm's reach"],
    );
    // Reachable at t = 0 but not later in the run.
    refused(
        &replaced("amplitude = [0.03, 0.04]", "amplitude = [0.7, 0.04]"),
        &["leader L1", "at t ="],
    );
}

#[test]
fn impossible_camera_geometry_is_refused() {
    refused(
        &replaced("mount_behind_tip = 0.30", "mount_behind_tip = 0.80"),
        &["shorter than link 2"],
    );
    refused(
        &replaced("height = 0.03 ", "height = 0.2 "),
        &["`marker.height`", "below `camera.mount_height`"],
    );
    refused(&replaced("width = 640", "width = 0"), &["`camera.width`"]);
    refused(
        &replaced("rate_hz = 100.0", "rate_hz = 5000.0"),
        &["exceeds the control rate"],
    );
}

#[test]
fn a_scenario_without_robots_is_refused() {
    let text = PAPER.split("[[leader]]").next().unwrap();
    refused(text, &["no [[follower]]"]);
}

#[test]
fn bad_command_line_values_exit_2() {
    let o = stereoservo(&["run", "--scenario", "no-such-scenario", "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no scenario file or built-in scenario named `no-such-scenario`"));

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");

    let o = stereoservo(&["run", "--duration=-1", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--duration"), "{}", stderr(&o));

    let o = stereoservo(&["run", "--noise-px", "nan", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));

    let o = stereoservo(&["run", "--frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bad_noise_settings_are_refused_with_their_key() {
    refused(
        &replaced("pixel_sigma = 0.0", "pixel_sigma = -2.0"),
        &["`noise.pixel_sigma` must be ≥ 0"],
    );
    refused(
        &replaced("centroid_sigma_px = 0.0", "centroid_sigma_px = -0.5"),
        &["`noise.centroid_sigma_px` must be ≥ 0"],
    );
    refused(
        &replaced("drop_prob = 0.0", "drop_prob = 1.5"),
        &["`noise.drop_prob` must be in [0, 1]"],
    );
    refused(
        &replaced("drop_prob = 0.0", "drop_prob = -0.1"),
        &["`noise.drop_prob` must be in [0, 1]"],
    );
    refused(
        &replaced("latency_frames = 0", "latency_frames = 0\njitter = 1.0"),
        &["unknown field `jitter`"],
    );
    refused(
        &replaced("latency_frames = 0", "latency_frames = 0\nfocal_scale = 0.0"),
        &["`noise.focal_scale` must be > 0"],
    );
    let o = stereoservo(&["run", "--pixel-sigma=-1", "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--pixel-sigma"), "{}", stderr(&o));
    let o = stereoservo(&["run", "--measure", "analytic", "--pixel-sigma", "4", "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("pixel_sigma"), "{}", stderr(&o));
}
