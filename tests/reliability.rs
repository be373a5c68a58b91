//! Reliability (issue 6): hostile scenarios, numerical and GPU faults,
//! lost sight, and the safety of the output directory. Every case states
//! what it gets: refused at validation (exit 2, naming the key or robot),
//! run with the problem logged, or stopped with every output finished
//! (exit 1).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use stereoservo::Scenario;
use stereoservo::record::summary::sight_statement;
use stereoservo::sim::{self, Analytic, Discard, EventKind, FollowerSample};

const PAPER: &str = include_str!("../scenarios/paper.toml");

fn stereoservo(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stereoservo"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("the binary runs")
}

/// `run --measure analytic --duration T --out DIR`, then `extra`.
fn analytic_run(out: &Path, duration: &str, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args = vec![
        "run",
        "--measure",
        "analytic",
        "--duration",
        duration,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    stereoservo(&args, env)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn replaced(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "no {from:?} to replace");
    text.replacen(from, to, 1)
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// `check` on `text`: exit 2, no panic, and every needle in the message.
fn refused(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "hostile.toml", text);
    let o = stereoservo(&["check", "--scenario", path.to_str().unwrap()], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from: {err}");
    }
}

/// A scenario with one leader and `n` followers in a chain, tips on a grid
/// 3 cm apart (each derives its own base).
fn many_followers(n: usize) -> String {
    let mut s = String::from(
        "name = \"many\"\nduration = 0.2\n[[leader]]\nid = \"L1\"\nbase = [1.26, 0.38]\ntip0 = [0.66, 0.38]\n",
    );
    for i in 0..n {
        let (x, y) = (0.36 - 0.03 * (i % 40) as f64, 0.23 - 0.03 * (i / 40) as f64);
        s += &format!("[[follower]]\nid = \"F{i}\"\ntip0 = [{x:.3}, {y:.3}]\nq0_deg = [240.0, -150.0]\n");
    }
    s += "[[edge]]\nfrom = \"L1\"\nto = \"F0\"\n";
    for i in 1..n {
        s += &format!("[[edge]]\nfrom = \"F{}\"\nto = \"F{i}\"\n", i - 1);
    }
    s
}

// ---- Hostile input ----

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
    // 2, before any GPU work.
    let err = stereoservo::sim::Rendered::new(&sc).err().expect("refused");
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("1001 robots"), "{err}");
}

#[test]
fn a_file_that_is_not_text_or_is_enormous_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let binary = dir.path().join("binary.toml");
    std::fs::write(&binary, [PAPER.as_bytes(), &[0xff, 0xfe, 0x00]].concat()).unwrap();
    let o = stereoservo(&["check", "--scenario", binary.to_str().unwrap()], &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("binary.toml") && stderr(&o).contains("not UTF-8"),
        "{}",
        stderr(&o)
    );

    let huge = dir.path().join("huge.toml");
    let file = std::fs::File::create(&huge).unwrap();
    file.set_len(17 << 20).unwrap(); // sparse: nothing is written
    let o = stereoservo(&["check", "--scenario", huge.to_str().unwrap()], &[]);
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
        ("rbf_nodes = 7", "rbf_nodes = 0", "`controller.rbf_nodes`"),
        ("rate_hz = 100.0", "rate_hz = 0.0", "`camera.rate_hz`"),
    ] {
        refused(&replaced(PAPER, from, to), &[needle]);
    }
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
    let mut short =
        Scenario::from_toml(&replaced(&text, "duration = 20.0", "duration = 10.0"), "x.toml").expect("valid");
    // --duration re-checks the reach over the longer run.
    let err = short.set_duration(20.0).expect_err("refused");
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
    let mut sc = Scenario::from_toml(&text, "singular.toml").expect("valid: a singular start is not an error");
    sc.set_duration(3.0).unwrap();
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

// ---- Numerical faults ----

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
    let mut sc = Scenario::paper();
    sc.set_duration(40.0).unwrap();
    sc.noise.centroid_sigma_px = 2.0;
    sc.controller.rbf.weight_bound = 0.5;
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

// ---- Lost sight ----

/// The paper with a narrower image (rows are the lateral direction) and
/// L1 swinging 15 cm up and down: neighbours leave the field of view.
fn narrow_view(height: u32) -> Scenario {
    let text = replaced(
        &replaced(
            PAPER,
            "amplitude = [0.03, 0.04]\nomega = [0.30, 0.15]",
            "amplitude = [0.0, 0.15]\nomega = [0.0, 1.0]",
        ),
        "height = 640",
        &format!("height = {height}"),
    );
    let mut sc = Scenario::from_toml(&text, "narrow.toml").unwrap();
    sc.set_duration(10.0).unwrap();
    sc
}

#[test]
fn a_neighbour_that_leaves_the_field_of_view_is_held_dropped_and_taken_back() {
    // L2 is F2's only leader: while it is out of view F2 has lost every
    // leader and follows its follower neighbours F1 and F3 alone.
    let sc = narrow_view(240);
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("runs");
    let f2 = &report.followers[1];
    let loss = f2
        .losses
        .iter()
        .find(|l| l.neighbour == "L2" && l.duration_s > sc.lost_hold_s && l.to_s.is_some())
        .unwrap_or_else(|| panic!("no long closed loss of L2: {:?}", f2.losses));
    assert!(loss.cause.contains("out of view"), "{}", loss.cause);
    let (from, to) = (loss.from_s, loss.to_s.unwrap());
    // The events tell the same story, in order: lost, dropped after the
    // hold time, seen again.
    let of_f2: Vec<_> = report
        .events
        .iter()
        .filter(|e| e.follower == "F2" && e.detail.starts_with("L2"))
        .collect();
    let at = |kind: EventKind, t: f64| of_f2.iter().any(|e| e.kind == kind && (e.t - t).abs() < 1e-9);
    assert!(at(EventKind::NeighbourLost, from), "{of_f2:?}");
    assert!(at(EventKind::NeighbourRecovered, to), "{of_f2:?}");
    let dropped = of_f2
        .iter()
        .find(|e| e.kind == EventKind::NeighbourDropped && e.t > from && e.t < to)
        .expect("dropped during the loss");
    assert!(dropped.t - from > sc.lost_hold_s && dropped.t - from < sc.lost_hold_s + 0.02);
    // F2 kept a target (its other neighbours) and a finite state throughout.
    assert!(series.iter().all(|(_, fs)| fs[1].m.iter().all(|v| v.is_finite())));
    let statement = sight_statement(&report).join("\n");
    assert!(
        statement.contains("F2 lost sight of") && statement.contains("L2 for"),
        "{statement}"
    );
}

#[test]
fn a_follower_that_loses_every_neighbour_holds_its_joints_then_takes_them_back() {
    let sc = narrow_view(160);
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("runs");
    let (k, blind) = report
        .followers
        .iter()
        .enumerate()
        .find_map(|(k, f)| {
            f.blind
                .iter()
                .find(|b| b.to_s.is_some() && b.duration_s > 0.2)
                .map(|b| (k, b.clone()))
        })
        .expect("a follower blind for a while, then seeing again");
    let id = &report.followers[k].id;
    assert!(
        report
            .events
            .iter()
            .any(|e| &e.follower == id && e.kind == EventKind::NoTarget && e.t == blind.from_s)
    );
    assert!(
        report
            .events
            .iter()
            .any(|e| &e.follower == id && e.kind == EventKind::TargetRegained && Some(e.t) == blind.to_s)
    );
    // While blind the joints stay where they were when sight was lost.
    let during: Vec<_> = series
        .iter()
        .filter(|(t, _)| *t > blind.from_s && *t < blind.to_s.unwrap())
        .collect();
    let q_lost = during.first().unwrap().1[k].q;
    for (t, fs) in &during {
        assert!(
            (fs[k].q - q_lost).norm() < 0.02,
            "{id} moved {} rad by t = {t}",
            (fs[k].q - q_lost).norm()
        );
    }
    let statement = sight_statement(&report).join("\n");
    assert!(
        statement.contains(&format!("{id} lost sight of")) && statement.contains("no neighbour at all"),
        "{statement}"
    );
}

#[test]
fn an_occluded_neighbour_is_reported_with_its_occluder_and_duration() {
    // In `paper`, rendered, F1 passes behind F2's own marker from about
    // 0.96 s to 1.54 s.
    if common::gpu().is_none() {
        return;
    }
    let mut sc = Scenario::paper();
    sc.set_duration(2.0).unwrap();
    let mut m = stereoservo::sim::Rendered::new(&sc).expect("a renderer");
    let report = sim::run(&sc, &mut m, &mut Discard).expect("runs");
    let occlusions: Vec<_> = report
        .followers
        .iter()
        .flat_map(|f| f.losses.iter().map(move |l| (f.id.clone(), l.clone())))
        .filter(|(_, l)| l.cause.contains("occluded by"))
        .collect();
    assert!(
        !occlusions.is_empty(),
        "{:?}",
        report.followers.iter().map(|f| &f.losses).collect::<Vec<_>>()
    );
    for (id, l) in &occlusions {
        let to = l.to_s.expect("seen again before 2 s");
        assert!(
            (l.duration_s - (to - l.from_s)).abs() < 1e-12 && l.duration_s > 0.0,
            "{id}: {l:?}"
        );
    }
    assert!(sight_statement(&report).iter().any(|s| s.contains("occluded by")));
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

// ---- GPU faults ----

#[test]
fn a_lost_gpu_device_ends_the_run_with_a_message_and_finished_outputs() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = stereoservo(
        &[
            "run",
            "--duration",
            "0.3",
            "--inject-gpu-loss-at",
            "0.1",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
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
    let o = stereoservo(
        &["run", "--duration", "0.2", "--quiet", "--out", out.to_str().unwrap()],
        &bogus,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("STEREOSERVO_BACKEND"), "{}", stderr(&o));
    assert!(!out.exists(), "a run that cannot start writes nothing");
}

// ---- Output safety ----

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

// ---- Long runs ----

#[test]
#[ignore = "25 min on a 2-core machine: cargo test --release --test reliability -- --ignored ten_minute"]
fn a_ten_minute_rendered_run_keeps_its_memory_flat() {
    // 600 s simulated at 100 Hz, rendered, with run.mcap: summary.json's
    // memory samples (every simulated minute) must not grow after the
    // first minute beyond what allocator noise explains.
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long");
    let o = stereoservo(
        &["run", "--duration", "600", "--quiet", "--out", out.to_str().unwrap()],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let samples = s["memory"].as_array().unwrap();
    let at = |t: f64| {
        samples
            .iter()
            .find(|m| m["t_s"].as_f64().unwrap() >= t - 1e-6)
            .unwrap_or_else(|| panic!("no memory sample at {t} s: {samples:?}"))
    };
    let (one, five, ten) = (at(60.0), at(300.0), at(600.0));
    eprintln!(
        "peak RSS at 1 / 5 / 10 min: {:.1} / {:.1} / {:.1} MB",
        one["peak_rss_mb"], five["peak_rss_mb"], ten["peak_rss_mb"]
    );
    let (rss1, rss10) = (one["rss_mb"].as_f64().unwrap(), ten["rss_mb"].as_f64().unwrap());
    assert!(rss10 < rss1 * 1.05 + 16.0, "RSS grew from {rss1} MB to {rss10} MB");
    assert!(ten["peak_rss_mb"].as_f64().unwrap() < one["peak_rss_mb"].as_f64().unwrap() * 1.05 + 16.0);
}
