//! Numerical and GPU faults: the run stops naming what failed, and every
//! output is finished.

use std::process::Command;

use stereoservo::sim::{self, Analytic, EventKind, FollowerSample};

use super::analytic_run;
use crate::common::{self, stderr, stereoservo, stereoservo_with_env, summary};

#[test]
fn a_nan_stops_the_run_naming_follower_time_and_quantity_with_every_output_finished() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = analytic_run(&out, "2", &["--inject-nan-at", "1.25"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("F1 at t = 1.2500 s: torque τ is not finite"), "{err}");
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("torque τ"), "{}", s["error"]);
    assert_eq!(s["ended_at_s"], 1.25);
    assert_eq!(s["timing"]["control_steps"], 1250);
    for f in [
        "timeseries.csv",
        "run.mcap",
        "plots/fig7_image_errors.png",
        "plots/fig4_trajectories.svg",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(
        std::fs::read_dir(&out)
            .unwrap()
            .all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".partial"))
    );
}

#[test]
fn rbf_weights_stay_within_their_bound_in_a_long_noisy_run() {
    // 2 px of centroid noise for 40 s with the bound set below the ‖Ŵ‖ the
    // noise-free run ends with (0.25–0.73): the projection must hold it,
    // say so, and the loop must still converge.
    let sc = common::paper_with(&[
        ("duration", "40.0"),
        ("noise.centroid_sigma_px", "2.0"),
        ("controller.rbf_weight_bound", "0.5"),
    ]);
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(3), &mut series).expect("runs");
    let worst = series
        .iter()
        .flat_map(|(_, fs)| fs.iter().map(|f| f.rbf_weight_norm))
        .fold(0.0, f64::max);
    assert!(worst <= 0.5 * (1.0 + 1e-9), "‖Ŵ‖ reached {worst}");
    assert!(report.followers.iter().any(|f| f.rbf_bounded_steps > 0));
    assert!(report.events.iter().any(|e| e.kind == EventKind::WeightBound));
    for f in &report.followers {
        assert!(
            f.final_containment_error_m < 0.01,
            "{}: {} m",
            f.id,
            f.final_containment_error_m
        );
    }
}

#[test]
fn a_lost_gpu_device_ends_the_run_with_a_message_and_finished_outputs() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = stereoservo(&[
        "run",
        "--duration",
        "0.3",
        "--inject-gpu-loss-at",
        "0.1",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("device lost") && !err.contains("panicked"), "{err}");
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert_eq!(s["ended_at_s"], 0.1);
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 10, "frames at 0 … 0.09 s");
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished MCAP has a summary");
    assert!(summary.stats.unwrap().message_count > 0);
}

#[test]
fn an_analytic_run_never_touches_the_gpu() {
    // A backend that cannot exist: any GPU initialisation would fail (exit
    // 2, as the rendered run shows); the analytic run does not care.
    let dir = tempfile::tempdir().unwrap();
    let bogus = [("STEREOSERVO_BACKEND", "no-such-backend")];
    let out = dir.path().join("a");
    let o = analytic_run(&out, "0.2", &["--quiet"], &bogus);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(summary(&out)["adapter"].is_null());
    let out = dir.path().join("r");
    let o = stereoservo_with_env(
        &["run", "--duration", "0.2", "--quiet", "--out", out.to_str().unwrap()],
        &bogus,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("STEREOSERVO_BACKEND"), "{}", stderr(&o));
    assert!(!out.exists(), "a run that cannot start writes nothing");
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_the_run_with_every_output_finished_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let child = Command::new(env!("CARGO_BIN_EXE_stereoservo"))
        .args([
            "run",
            "--measure",
            "analytic",
            "--duration",
            "100000",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the run is under way (its time series has rows).
    let started = std::time::Instant::now();
    while std::fs::metadata(out.join("timeseries.csv.partial")).map_or(0, |m| m.len()) < 100_000 {
        assert!(started.elapsed().as_secs() < 60, "the run never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted at t ="), "{err}");
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted");
    let t = s["ended_at_s"].as_f64().unwrap();
    assert!(t > 0.0 && t < 100000.0);
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "run.mcap is finished");
    assert!(out.join("timeseries.csv").exists() && out.join("plots/fig5_positions.png").exists());
}
