//! The closed loop through pixels (`--measure rendered`, the default): the
//! paper scenario noise-free and with noise, determinism. Each runs the
//! real binary; the noise-free run is the scenario's full 20 s (about a
//! minute on llvmpipe), the noisy ones 10 s, which is past every
//! follower's hull entry.

use crate::common::{self, PAPER};

fn run(out: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["run", "--quiet", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = common::stereoservo(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    common::summary(out)
}

fn followers(s: &serde_json::Value) -> &Vec<serde_json::Value> {
    s["followers"].as_array().unwrap()
}

#[test]
fn paper_through_pixels_is_contained_within_2_mm_and_every_loss_is_explained() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let s = run(dir.path(), &[]);
    assert_eq!(s["measure"], "rendered");
    assert!(s["adapter"]["name"].is_string(), "the adapter is recorded");
    assert_eq!(s["timing"]["frames_rendered"], 2001);
    for f in followers(&s) {
        let id = f["id"].as_str().unwrap();
        let err = f["final_containment_error_m"].as_f64().unwrap();
        let entry = f["hull_entry_time_s"].as_f64().unwrap_or(f64::INFINITY);
        println!(
            "{id}: containment {:.3} mm, hull entry {entry:.3} s, lost {}",
            err * 1e3,
            f["lost_measurements"]
        );
        assert!(entry <= 10.0, "{id} enters the hull at {entry} s");
        assert!(err <= 2e-3, "{id}: {err} m");
    }
    for e in s["event_log"].as_array().unwrap() {
        if e["kind"] != "neighbour_lost" {
            continue;
        }
        let (t, detail) = (e["t"].as_f64().unwrap(), e["detail"].as_str().unwrap());
        println!("  t = {t:.2} s {}: {detail}", e["follower"]);
        assert!(t < 5.0, "a measurement lost after 5 s: {e}");
        assert!(
            detail.contains("ground truth: occluded") || detail.contains("ground truth: out of view"),
            "a loss the ground truth does not explain: {e}"
        );
    }
}

#[test]
fn centroid_jitter_of_1_px_still_converges_within_5_mm() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let s = run(dir.path(), &["--noise-px", "1", "--duration", "10"]);
    for f in followers(&s) {
        let err = f["final_containment_error_m"].as_f64().unwrap();
        println!("{}: containment {:.3} mm with 1 px centroid jitter", f["id"], err * 1e3);
        assert!(f["hull_entry_time_s"].is_number(), "{} ends outside the hull", f["id"]);
        assert!(err <= 5e-3, "{}: {err} m", f["id"]);
    }
}

#[test]
fn image_noise_of_8_grey_levels_still_converges_within_5_mm() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let s = run(dir.path(), &["--pixel-sigma", "8", "--duration", "10"]);
    for f in followers(&s) {
        let err = f["final_containment_error_m"].as_f64().unwrap();
        println!("{}: containment {:.3} mm with σ = 8 grey levels", f["id"], err * 1e3);
        assert!(f["hull_entry_time_s"].is_number(), "{} ends outside the hull", f["id"]);
        assert!(err <= 5e-3, "{}: {err} m", f["id"]);
    }
}

#[test]
fn same_scenario_and_seed_give_identical_time_series_and_logs() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (mut series, mut logs) = (Vec::new(), Vec::new());
    for k in 0..2 {
        let out = dir.path().join(format!("run{k}"));
        run(
            &out,
            &[
                "--duration",
                "0.3",
                "--pixel-sigma",
                "4",
                "--noise-px",
                "0.5",
                "--seed",
                "7",
            ],
        );
        series.push(std::fs::read(out.join("timeseries.csv")).unwrap());
        logs.push(std::fs::read(out.join("run.mcap")).unwrap());
    }
    assert!(series[0] == series[1], "two runs with the same seed differ");
    assert!(
        logs[0] == logs[1],
        "two runs with the same seed wrote different run.mcap bytes"
    );
}

#[test]
fn run_mcap_holds_every_topic_with_simulated_log_times() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), &["--duration", "1"]);
    let bytes = std::fs::read(dir.path().join("run.mcap")).unwrap();
    let mut counts: std::collections::BTreeMap<String, (String, usize, u64, u64)> = Default::default();
    for message in mcap::MessageStream::new(&bytes).expect("a valid MCAP file") {
        let m = message.expect("every message reads back");
        let schema = m.channel.schema.as_ref().map_or(String::new(), |s| s.name.clone());
        let e = counts
            .entry(m.channel.topic.clone())
            .or_insert((schema, 0, u64::MAX, 0));
        e.1 += 1;
        e.2 = e.2.min(m.log_time);
        e.3 = e.3.max(m.log_time);
    }
    for (topic, schema, n) in [
        ("/tf", "foxglove.FrameTransforms", 101),
        ("/scene", "foxglove.SceneUpdate", 101),
        ("/F1/left/image", "foxglove.RawImage", 11),
        ("/F4/right/image", "foxglove.RawImage", 11),
        ("/F2/left/calibration", "foxglove.CameraCalibration", 11),
        ("/F3/state", "followerstate.FollowerState", 101),
        ("/F1/features", "neighbourfeatures.NeighbourFeatures", 101),
        ("/events", "foxglove.Log", 1),
    ] {
        let (s, count, first, last) = counts.get(topic).unwrap_or_else(|| panic!("no {topic} in {counts:?}"));
        assert_eq!(s, schema, "{topic}");
        if topic == "/events" {
            assert!(*count >= 1);
        } else {
            assert_eq!(*count, n, "{topic}");
            // Log time is simulated time: frames at 0 … 1 s.
            assert_eq!((*first, *last), (0, 1_000_000_000), "{topic}");
        }
    }
}

/// Motion blur: a marker moving across the image during the exposure
/// smears along its motion; a still one does not change.
#[test]
fn exposure_blur_smears_a_moving_marker_along_its_motion() {
    use nalgebra::Vector2;
    use stereoservo::Scenario;
    use stereoservo::rendered::Rendered;
    use stereoservo::sim::Measurement;
    use stereoservo::world::WorldSnapshot;
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    // F2 swings its elbow fast; everyone else is still.
    let followers: Vec<_> = sc
        .followers()
        .iter()
        .enumerate()
        .map(|(i, f)| {
            (
                f.q0,
                if i == 1 {
                    Vector2::new(0.0, 3.0)
                } else {
                    Vector2::zeros()
                },
            )
        })
        .collect();
    let leader_q: Vec<_> = sc
        .leaders()
        .iter()
        .map(|l| l.trajectory.joint_angles(sc.arm(), 0.0).unwrap())
        .collect();
    let world = WorldSnapshot::new(&sc, 0.01, &followers, &leader_q);
    let blobs_with = |sc: &Scenario| {
        let mut m = Rendered::new(ctx.clone(), sc).unwrap();
        m.measure(sc, &world).unwrap();
        m.blobs()[0].clone()
    };
    let sharp = blobs_with(&sc);
    let blurred = blobs_with(&common::with(
        &sc,
        &[("noise.exposure_s", "0.01"), ("noise.blur_subframes", "8")],
    ));
    let find =
        |blobs: &[stereoservo::vision::extract::Blob], robot: usize| *blobs.iter().find(|b| b.robot == robot).unwrap();
    // In F1's left view: F2 (robot 1) moves, L1 (robot 4) does not.
    let (a, b) = (find(&sharp, 1), find(&blurred, 1));
    let extent = |b: &stereoservo::vision::extract::Blob| (b.bbox[2] - b.bbox[0], b.bbox[3] - b.bbox[1]);
    println!("F2 in F1's view: sharp bbox {:?}, blurred {:?}", extent(&a), extent(&b));
    let (sa, sb) = (extent(&a), extent(&b));
    assert!(sb.0 + sb.1 >= sa.0 + sa.1 + 3, "the moving marker is not smeared");
    let (c, d) = (find(&sharp, 4), find(&blurred, 4));
    assert!(
        (c.u - d.u).abs() < 0.02 && (c.v - d.v).abs() < 0.02,
        "a still marker moved under blur"
    );
}

#[test]
fn large_runs_through_pixels_with_32_views_per_frame() {
    // 16 followers, 6 leaders (22 of the palette's 24 colours), 1 s: every
    // frame renders 32 views, nearly every neighbour is measured, and every
    // follower's image error is falling (measured: to 0.3–0.6 of its worst
    // by 1 s; the followers far from their target take a few seconds).
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let s = run(dir.path(), &["--scenario", "large", "--duration", "1", "--no-mcap"]);
    assert_eq!(s["scenario"], "large");
    assert_eq!(s["status"], "complete");
    assert_eq!(s["timing"]["frames_rendered"], 101);
    let fs = followers(&s);
    assert_eq!(fs.len(), 16);
    let sc = stereoservo::Scenario::from_builtin("large").unwrap();
    let observations: usize = (0..16).map(|i| sc.graph().neighbours(i).count() * 101).sum();
    let lost: u64 = fs.iter().map(|f| f["lost_measurements"].as_u64().unwrap()).sum();
    assert!(
        (lost as f64) < 0.05 * observations as f64,
        "{lost} of {observations} observations lost"
    );
    for f in fs {
        let (last, max) = (
            f["final_image_error_px"].as_f64().unwrap(),
            f["max_image_error_px"].as_f64().unwrap(),
        );
        assert!(
            last < 0.75 * max,
            "{}: ‖e‖ {last} px at 1 s, {max} px at worst",
            f["id"]
        );
    }
}

#[test]
fn gpu_extraction_closes_the_loop_like_the_cpu_and_ignores_which_outputs_are_on() {
    // `[render] extract = "gpu"` forces the moments shader (auto picks the
    // CPU extractor on llvmpipe). Its measurements differ from the CPU's
    // by the fixed-point rounding of α only: at t = 0, where both see the
    // same images, the image errors agree to 1e-3 px. In the loop the
    // differences then grow through the transient (the velocity fit and
    // gains of ~90 px errors amplify them: measured 1.3 mm at 0.5 s) and
    // shrink again as the followers converge (1 µm apart at 4 s). And
    // whether run.mcap wants images (then read back) must not change a
    // single measurement.
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let with = |extract: &str| {
        let path = dir.path().join(format!("{extract}.toml"));
        std::fs::write(
            &path,
            PAPER.replacen("extract = \"auto\"", &format!("extract = \"{extract}\""), 1),
        )
        .unwrap();
        path
    };
    let (gpu, cpu) = (with("gpu"), with("cpu"));
    assert!(std::fs::read_to_string(&gpu).unwrap().contains("extract = \"gpu\""));
    let series = |scenario: &std::path::Path, name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["--scenario", scenario.to_str().unwrap(), "--duration", "0.5"];
        args.extend_from_slice(extra);
        run(&out, &args);
        std::fs::read_to_string(out.join("timeseries.csv")).unwrap()
    };
    let gpu_quiet = series(&gpu, "gpu-no-mcap", &["--no-mcap"]);
    let gpu_mcap = series(&gpu, "gpu-mcap", &["--image-every", "3"]);
    assert_eq!(
        gpu_quiet, gpu_mcap,
        "reading images back for run.mcap changed the measurements"
    );
    let cpu_quiet = series(&cpu, "cpu-no-mcap", &["--no-mcap"]);
    let header: Vec<&str> = gpu_quiet.lines().next().unwrap().split(',').collect();
    let rows = |text: &str| -> Vec<Vec<f64>> {
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
            .collect()
    };
    let (g, c) = (rows(&gpu_quiet), rows(&cpu_quiet));
    let cols = |suffixes: &[&str]| -> Vec<usize> {
        (0..header.len())
            .filter(|&i| suffixes.iter().any(|s| header[i].ends_with(s)))
            .collect()
    };
    for i in cols(&["_e_x1", "_e_y", "_e_sigma"]) {
        assert!(
            (g[0][i] - c[0][i]).abs() < 1e-3,
            "{} at t = 0: {} vs {}",
            header[i],
            g[0][i],
            c[0][i]
        );
    }
    let mut worst: f64 = 0.0;
    for (gr, cr) in g.iter().zip(&c) {
        for i in cols(&["_x", "_y"]) {
            worst = worst.max((gr[i] - cr[i]).abs());
        }
    }
    assert!(
        worst < 5e-3,
        "tips differ by {worst} m between the GPU and CPU extraction"
    );
}

/// `stereoservo sweep` with `args` into a fresh directory: per row, the
/// varied values, the status, the worst final containment error (m) and
/// the last hull entry (s, NaN if a follower ends outside).
fn sweep(dir: &std::path::Path, name: &str, args: &[&str]) -> Vec<(Vec<String>, String, f64, f64)> {
    let out = dir.join(name);
    let mut all = vec!["sweep", "--quiet", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = common::stereoservo(&all);
    assert!(o.status.success(), "{name}: {} {}", o.status, common::stderr(&o));
    let text = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (seed, status) = (col("seed"), col("status"));
    let (err, entry) = (col("max_final_containment_error_m"), col("max_hull_entry_time_s"));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let num = |k: usize| c[k].parse().unwrap_or(f64::NAN);
            (
                c[..seed].iter().map(|s| s.to_string()).collect(),
                c[status].to_string(),
                num(err),
                num(entry),
            )
        })
        .collect()
}

/// With the set-point taught from the own marker (the default), a
/// calibration error of 5 % in f or 10 % in B leaves every follower inside
/// the hull and on its target through pixels too.
#[test]
fn calibration_errors_through_pixels_stay_contained_with_a_taught_set_point() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, vary) in [
        ("focal", "noise.focal_scale=0.95,1.05"),
        ("baseline", "noise.baseline_scale=0.9,1.1"),
    ] {
        for (values, status, err, entry) in sweep(
            dir.path(),
            name,
            &["--vary", vary, "--seeds", "1", "--duration", "10", "--jobs", "2"],
        ) {
            println!(
                "{name} {values:?}: worst containment {:.3} mm, last hull entry {entry:.3} s",
                err * 1e3
            );
            assert_eq!(status, "ok");
            assert!(err <= 5e-3, "{values:?}: {err} m");
            assert!(entry.is_finite(), "{values:?}: a follower ends outside the hull");
        }
    }
}

/// Analytic noise is as honest as rendered noise: the same jitter enters
/// the same measurement chain (the neighbours' velocities estimated from
/// the noisy positions in both), so the worst containment errors agree
/// within a factor of 2 (20 s, 3 seeds each).
#[test]
fn analytic_and_rendered_runs_degrade_alike_under_centroid_noise() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let worst = |measure: &str| -> Vec<f64> {
        let rows = sweep(
            dir.path(),
            measure,
            &[
                "--measure",
                measure,
                "--noise-px",
                "1",
                "--seeds",
                "3",
                "--duration",
                "20",
                "--jobs",
                "2",
            ],
        );
        rows.iter().map(|r| r.2).collect()
    };
    let (analytic, rendered) = (worst("analytic"), worst("rendered"));
    println!(
        "worst containment at 1 px, mm: analytic {:?}, rendered {:?}",
        analytic.iter().map(|e| (e * 1e4).round() / 10.0).collect::<Vec<_>>(),
        rendered.iter().map(|e| (e * 1e4).round() / 10.0).collect::<Vec<_>>()
    );
    let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    let ratio = max(&rendered) / max(&analytic);
    assert!((0.5..=2.0).contains(&ratio), "rendered / analytic = {ratio}");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ratio = mean(&rendered) / mean(&analytic);
    assert!((0.5..=2.0).contains(&ratio), "mean rendered / analytic = {ratio}");
}

#[test]
fn paper_read_by_a_30_us_rolling_shutter_stays_converged() {
    let Some(_ctx) = common::gpu() else { return };
    let rms = |extra: &[&str]| {
        let dir = tempfile::tempdir().unwrap();
        let mut args = vec!["--duration", "14", "--set", "metrics.window=[7.0]"];
        args.extend_from_slice(extra);
        let s = run(dir.path(), &args);
        for f in followers(&s) {
            assert!(f["hull_entry_time_s"].is_number(), "{} ends outside the hull", f["id"]);
        }
        s["max_steady_containment_rms_m"].as_f64().unwrap()
    };
    let global = rms(&[]);
    let rolling = rms(&["--set", "camera.line_time_s=30e-6"]);
    println!(
        "worst steady RMS over [7, 14] s: global shutter {:.4} mm, 30 µs rolling shutter {:.4} mm",
        global * 1e3,
        rolling * 1e3
    );
    assert!(rolling <= 1.5 * global, "{rolling} vs {global}");
}

/// Each follower's taught m_d at the end of a run (`summary.json`'s
/// `desired_features_px`) and its own-marker frames not taught from.
fn set_points(dir: &std::path::Path, name: &str, extra: &[&str]) -> Vec<([f64; 3], u64)> {
    let s = run(&dir.join(name), extra);
    followers(&s)
        .iter()
        .map(|f| {
            let m: Vec<f64> = f["desired_features_px"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            ([m[0], m[1], m[2]], f["own_marker_hidden_frames"].as_u64().unwrap())
        })
        .collect()
}

/// Set-points are measured alike in both modes: at 1 px of jitter the
/// taught σ_d of 10 seeds scatters about the noise-free one by the same
/// amount in analytic and rendered runs (within 1.5×; the own marker is
/// jittered in both, from the same stream).
#[test]
fn taught_set_points_scatter_alike_in_analytic_and_rendered_runs() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    // Taught at 0.99 s and reached over the next 100 frames.
    let spread = |measure: &str| {
        let base = ["--measure", measure, "--duration", "2.1"];
        let clean = set_points(dir.path(), &format!("{measure}-clean"), &base);
        let mut squares = Vec::new();
        for seed in 0..10 {
            let set = format!("seed={seed}");
            let mut args = base.to_vec();
            args.extend_from_slice(&["--noise-px", "1", "--set", &set]);
            let noisy = set_points(dir.path(), &format!("{measure}-{seed}"), &args);
            for (n, c) in noisy.iter().zip(&clean) {
                squares.push((n.0[2] - c.0[2]).powi(2));
            }
        }
        (squares.iter().sum::<f64>() / squares.len() as f64).sqrt()
    };
    let (analytic, rendered) = (spread("analytic"), spread("rendered"));
    println!("taught σ_d's RMS scatter at 1 px over 10 seeds: analytic {analytic:.4} px, rendered {rendered:.4} px");
    // The median of 100 frames of σ = x1 − x2 (each view's 1 px): about
    // 1.25 × √2 / 10 = 0.18 px.
    assert!((0.1..0.3).contains(&analytic), "analytic {analytic} px");
    let ratio = rendered / analytic;
    assert!((1.0 / 1.5..1.5).contains(&ratio), "rendered / analytic = {ratio}");
}

/// A partly hidden own marker teaches nothing in the first teaching: with
/// 30 % of frames dropped `paper`'s first teaching runs past 1.03–1.14 s,
/// when F2's marker covers a quarter of F1's in F1's cameras; F1 keeps
/// those frames out and is taught what its uncovered peers are (every
/// follower's own view is the same), not a dragged centroid.
#[test]
fn an_own_marker_covered_during_the_first_teaching_teaches_nothing() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let sp = set_points(
        dir.path(),
        "dropped",
        &["--duration", "4", "--set", "noise.drop_prob=0.3"],
    );
    let (f1, peers) = (&sp[0], &sp[1..]);
    println!("F1: m_d {:?}, {} frames hidden; F2 {:?}", f1.0, f1.1, peers[0].0);
    assert!(f1.1 > 20, "F1's own marker is covered: {} frames", f1.1);
    for (k, peer) in peers.iter().enumerate() {
        assert_eq!(peer.1, 0, "F{}'s own marker is never covered", k + 2);
        for c in 0..3 {
            assert!(
                (f1.0[c] - peer.0[c]).abs() < 0.005,
                "F1 taught {:?}, F{} {:?}",
                f1.0,
                k + 2,
                peer.0
            );
        }
    }
}
