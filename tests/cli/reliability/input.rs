//! Hostile input: huge, malformed, impossible or degenerate scenarios.

use stereoservo::Scenario;
use stereoservo::sim::{self, Analytic, Discard, EventKind, FollowerSample};

use super::many_followers;
use crate::common::{self, PAPER, refused, replaced, stderr, stereoservo};

#[test]
fn ten_thousand_followers_are_refused_at_once_naming_the_limit() {
    let started = std::time::Instant::now();
    refused(&many_followers(10_000), &["10001 robots", "at most 1024"]);
    assert!(started.elapsed().as_secs_f64() < 10.0, "{:?}", started.elapsed());
}

#[test]
fn a_thousand_followers_validate_and_run_analytically_but_not_rendered() {
    let started = std::time::Instant::now();
    let sc = Scenario::from_toml(&many_followers(1000), "many.toml").expect("valid");
    let validation = started.elapsed();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut Discard).expect("runs");
    assert_eq!(report.followers.len(), 1000);
    assert!(
        report
            .followers
            .iter()
            .all(|f| f.final_position.iter().all(|v| v.is_finite()))
    );
    eprintln!(
        "1000 followers: validation {validation:?}, 0.2 s simulated in {:?}",
        started.elapsed()
    );
    // Markers are told apart by colour in rendered frames: refused, exit
    // 2, before any GPU work (the command line checks before it opens a
    // GPU context), and by the rendered measurement itself.
    let err = stereoservo::render::check_distinct_colours(&sc).expect_err("refused");
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("1001 robots"), "{err}");
    let Some(ctx) = common::gpu() else { return };
    let err = stereoservo::rendered::Rendered::new(ctx, &sc).err().expect("refused");
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("1001 robots"), "{err}");
}

#[test]
fn a_file_that_is_not_text_or_is_enormous_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let binary = dir.path().join("binary.toml");
    std::fs::write(&binary, [PAPER.as_bytes(), &[0xff, 0xfe, 0x00]].concat()).unwrap();
    let o = stereoservo(&["check", "--scenario", binary.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("binary.toml") && stderr(&o).contains("not UTF-8"),
        "{}",
        stderr(&o)
    );

    let huge = dir.path().join("huge.toml");
    let file = std::fs::File::create(&huge).unwrap();
    file.set_len(17 << 20).unwrap(); // sparse: nothing is written
    let o = stereoservo(&["check", "--scenario", huge.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("a scenario file is at most"), "{}", stderr(&o));
}

#[test]
fn a_gigantic_image_is_refused_before_anything_is_allocated() {
    let text = replaced(
        &replaced(PAPER, "width = 640", "width = 100000"),
        "height = 640",
        "height = 100000",
    );
    refused(&text, &["`camera.width` must be in 1..=32768 px, got 100000"]);
}

#[test]
fn zero_and_negative_sizes_are_refused_with_their_key() {
    for (from, to, needle) in [
        ("l1 = 0.46", "l1 = 0.0", "`arm.l1`"),
        ("l2 = 0.76", "l2 = -0.76", "`arm.l2`"),
        ("width = 640", "width = 0", "`camera.width`"),
        ("height = 640", "height = -640", "height"),
        ("focal_px = 400.0", "focal_px = -1.0", "`camera.focal_px`"),
        ("baseline = 0.06", "baseline = 0.0", "`camera.baseline`"),
        ("radius = 0.008", "radius = -0.008", "`marker.radius`"),
        ("dt = 0.001", "dt = -0.001", "`dt`"),
        ("duration = 20.0", "duration = 0.0", "`duration`"),
        ("rbf_nodes = 4", "rbf_nodes = 0", "`controller.rbf_nodes`"),
        ("rate_hz = 100.0", "rate_hz = 0.0", "`camera.rate_hz`"),
    ] {
        refused(&replaced(PAPER, from, to), &[needle]);
    }
}

#[test]
fn a_metrics_window_that_is_not_an_interval_of_time_is_refused_with_its_key() {
    for (to, needle) in [
        (
            "window = [20.0, 10.0]",
            "`metrics.window` = [20, 10] must end after it starts",
        ),
        (
            "window = [1.0, 2.0, 3.0]",
            "`metrics.window` must be [t0, t1] or [t0] (s, to the end of the run), got 3",
        ),
        ("window = []", "got 0 values"),
        ("window = [-1.0]", "`metrics.window` must be ≥ 0"),
        ("window = [nan]", "`metrics.window` must be a finite number"),
        ("window = \"late\"", "invalid type"),
    ] {
        refused(&replaced(PAPER, "window = [20.0]", to), &[needle]);
    }
    // A window the run does not reach is valid: its figures are empty.
    let sc = Scenario::from_toml(PAPER, "paper.toml").expect("valid");
    assert_eq!(sc.metrics_window(), [20.0, 20.0]);
    assert_eq!(sc.with_set("duration", "62.0").unwrap().metrics_window(), [20.0, 62.0]);
    let half = Scenario::from_toml(&replaced(PAPER, "window = [20.0]", ""), "x.toml").expect("valid");
    assert_eq!(half.metrics_window(), [10.0, 20.0], "the second half by default");
}

#[test]
fn a_cyclic_follower_graph_without_a_leader_path_is_refused() {
    // F1 → F2 → F3 → F1 observe each other in a cycle; only F4 sees a leader.
    let head = PAPER.split("[[edge]]").next().unwrap();
    let edges = [("F1", "F2"), ("F2", "F3"), ("F3", "F1"), ("L3", "F4")];
    let mut text = head.to_string();
    for (from, to) in edges {
        text += &format!("[[edge]]\nfrom = \"{from}\"\nto = \"{to}\"\n\n");
    }
    refused(&text, &["follower F1 has no directed path from any leader", "Lemma 1"]);
}

#[test]
fn a_leader_that_leaves_the_reach_mid_run_is_refused_at_validation_with_the_time() {
    // L1 reaches at t = 0 and leaves the annulus near t = 15.7 s (sin = 1):
    // refused for the 20 s run, naming the time; valid for a 10 s run.
    let text = replaced(
        PAPER,
        "amplitude = [0.03, 0.04]\nomega = [0.30, 0.15]",
        "amplitude = [-0.7, 0.0]\nomega = [0.1, 0.0]",
    );
    refused(&text, &["leader L1", "outside the arm's reach", "at t = 1"]);
    let short = Scenario::from_toml(&replaced(&text, "duration = 20.0", "duration = 10.0"), "x.toml").expect("valid");
    // --duration re-checks the reach over the longer run.
    let err = short.with_set("duration", "20.0").expect_err("refused");
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("leader L1"), "{err}");
    // A brief excursion is still found: swinging across the base–tip line,
    // the tip passes the outer edge of the reach (1.22 m) by 0.7 mm for
    // 11 ms of every 0.9 s period, less than the 14 ms between 64 samples
    // per period.
    let poke = replaced(
        PAPER,
        "amplitude = [0.03, 0.04]\nomega = [0.30, 0.15]",
        "amplitude = [0.0, 1.063]\nomega = [0.0, 7.0]",
    );
    refused(&poke, &["leader L1", "outside the arm's reach"]);
}

#[test]
fn an_arm_started_at_its_singularity_runs_with_the_damping_logged() {
    // q2 = 0: link 2 stretched along link 1, the depth direction of J_i
    // is lost.
    let text = replaced(PAPER, "q0_deg = [240.0, -150.0]", "q0_deg = [240.0, 0.0]");
    let sc = Scenario::from_toml(&text, "singular.toml").expect("valid: a singular start is not an error");
    let sc = common::with(&sc, &[("duration", "3.0")]);
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("runs");
    let f1 = &report.followers[0];
    assert!(f1.damped_steps > 0);
    assert!(
        report
            .events
            .iter()
            .any(|e| e.follower == "F1" && e.kind == EventKind::DampingOn && e.t == 0.0),
        "{:?}",
        report.events
    );
    assert!(
        series
            .iter()
            .all(|(_, fs)| fs.iter().all(|f| f.tau.iter().all(|v| v.is_finite())))
    );
}

#[test]
fn coincident_markers_are_refused_naming_both_robots() {
    let text = replaced(PAPER, "tip0 = [0.31, 0.33]", "tip0 = [0.36, 0.235]");
    refused(&text, &["F1 and F2", "0.0050 m apart", "overlap"]);
}

#[test]
fn a_camera_farther_behind_the_tip_than_link_2_is_long_is_refused() {
    refused(
        &replaced(PAPER, "mount_behind_tip = 0.30", "mount_behind_tip = 0.80"),
        &["mount_behind_tip", "shorter than link 2"],
    );
}
