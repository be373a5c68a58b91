//! Region-of-interest tracking (`[render] roi`, on by default): rendering,
//! reading back and extracting only windows around the tracked markers
//! must change nothing but the speed. Each case runs with `roi = true` and
//! `roi = false` and compares timeseries.csv byte for byte, the
//! `/F/features` messages of run.mcap, and the summaries' events; the
//! windowed run must have rendered windows, and the true scene must never
//! have caught a marker the tracker's own checks let through.

use std::path::{Path, PathBuf};

use crate::common;

/// `stereoservo run` rendered of `scenario` for `duration` s with `sets`,
/// into `dir/name`. Images go into run.mcap on the first frame only, so
/// that the frames an output keeps (rendered whole) do not hide the
/// windowed ones.
fn run(dir: &Path, name: &str, scenario: &str, duration: &str, sets: &[String], hooks: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec![
        "run",
        "--quiet",
        "--scenario",
        scenario,
        "--duration",
        duration,
        "--image-every",
        "100000",
        "--out",
        out.to_str().unwrap(),
    ];
    for s in sets {
        args.extend(["--set", s.as_str()]);
    }
    args.extend(hooks);
    let o = common::stereoservo(&args);
    assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    out
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Every `/F/features` message as (topic, log time, bytes), in order.
fn features(out: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic.ends_with("/features"))
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
        .collect()
}

/// How the windowed run renders the full views that no output keeps.
#[derive(Clone, Copy, PartialEq)]
enum Full {
    /// As windows around every marker (the pixels are measured as
    /// rendered, through a pinhole).
    AsWindows,
    /// Whole (image noise, motion blur or a lens).
    Whole,
}

/// Runs `scenario` with and without `roi` and compares the outputs;
/// returns the windowed run's summary.
fn assert_same_measurements(
    name: &str,
    scenario: &str,
    duration: &str,
    sets: &[&str],
    full: Full,
) -> serde_json::Value {
    assert_same_measurements_with(name, scenario, duration, sets, &[], full)
}

/// As [`assert_same_measurements`], with test hooks (hidden `run` flags).
fn assert_same_measurements_with(
    name: &str,
    scenario: &str,
    duration: &str,
    sets: &[&str],
    hooks: &[&str],
    full: Full,
) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let with = |roi: bool| {
        let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        all.push(format!("render.roi={roi}"));
        all
    };
    let on = run(dir, &format!("{name}-roi"), scenario, duration, &with(true), hooks);
    let off = run(dir, &format!("{name}-whole"), scenario, duration, &with(false), hooks);
    let series = std::fs::read(on.join("timeseries.csv")).unwrap();
    assert!(series.len() > 10_000, "{name}: a time series was written");
    assert!(
        series == std::fs::read(off.join("timeseries.csv")).unwrap(),
        "{name}: roi = true and roi = false wrote different timeseries.csv"
    );
    let (fa, fb) = (features(&on), features(&off));
    assert!(!fa.is_empty(), "{name}: run.mcap has /F/features");
    assert!(fa == fb, "{name}: run.mcap's /F/features differ");
    let (sa, sb) = (summary(&on), summary(&off));
    assert_eq!(sa["events"], sb["events"], "{name}: the events differ");
    assert_eq!(sa["event_log"], sb["event_log"], "{name}: the event logs differ");
    assert!(sb["roi"].is_null(), "{name}: no counts without roi");
    let roi = sa["roi"].clone();
    let count = |key: &str| roi[key].as_u64().unwrap();
    assert!(count("windowed_views") > 0, "{name}: windows were rendered: {roi}");
    assert_eq!(count("guard_views"), 0, "{name}: the tracker let a miss through: {roi}");
    let frames = sa["timing"]["frames_rendered"].as_u64().unwrap();
    let views = 2 * sa["followers"].as_array().unwrap().len() as u64;
    assert_eq!(
        count("full_views") + count("windowed_views"),
        frames * views,
        "{name}: every view is counted once"
    );
    // The first frame's images go into run.mcap: its views are rendered
    // whole.
    let as_windows = count("full_views_as_windows");
    match full {
        Full::AsWindows => assert!(
            as_windows > 0 && as_windows <= count("full_views") - views,
            "{name}: full views were rendered as windows but the first frame's: {roi}"
        ),
        Full::Whole => assert_eq!(as_windows, 0, "{name}: every full view was rendered whole: {roi}"),
    }
    println!(
        "{name}: {} bytes of time series, {} feature messages, identical; roi {roi}",
        series.len(),
        fa.len()
    );
    sa
}

#[test]
fn roi_measures_what_whole_frames_do_on_paper() {
    let Some(_ctx) = common::gpu() else { return };
    let roi = &assert_same_measurements("paper", "paper", "20", &[], Full::AsWindows)["roi"];
    assert!(roi["full_view_fraction"].as_f64().unwrap() < 0.2, "{roi}");
}

#[test]
fn roi_measures_what_whole_frames_do_on_large() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements("large", "large", "2", &[], Full::AsWindows);
}

/// Through a lens the tracker's windows, the culling and its truth check
/// go through the lens too.
#[test]
fn roi_measures_what_whole_frames_do_through_a_wide_lens() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements("wide_lens", "wide_lens", "4", &[], Full::Whole);
}

#[test]
fn roi_measures_what_whole_frames_do_with_pixel_and_shot_noise() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements(
        "noise",
        "paper",
        "3",
        &["noise.pixel_sigma=4.0", "noise.full_well=2000.0"],
        Full::Whole,
    );
}

#[test]
fn roi_measures_what_whole_frames_do_with_latency_and_drops() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements(
        "latency",
        "paper",
        "3",
        &["noise.latency_frames=2", "noise.drop_prob=0.2"],
        Full::AsWindows,
    );
}

#[test]
fn roi_measures_what_whole_frames_do_with_motion_blur() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements(
        "blur",
        "paper",
        "2",
        &["noise.exposure_s=0.008", "noise.blur_subframes=4"],
        Full::Whole,
    );
}

/// Read by a rolling shutter the culling sweeps each instance over the
/// readout, the markers' reaches bound the rolling impostors, the windows
/// grow by the readout, and the truth check boxes the sheared image; `paper`'s swinging leader L1 moves its marker fast across the
/// rows (a 60 µs line time: 38 ms to read 640 rows).
#[test]
fn roi_measures_what_whole_frames_do_with_a_rolling_shutter() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements(
        "rolling",
        "paper",
        "4",
        &[
            "camera.line_time_s=60e-6",
            "leader.L1.amplitude=[0.25, 0.0]",
            "leader.L1.omega=[1.5, 1.5]",
        ],
        Full::AsWindows,
    );
}

/// The GPU extraction settles each robot from its own moments, or from
/// the moments over the component the CPU finds where its colour is not
/// one compact blob (a speck where two other markers blend), so a
/// windowed view settles its markers as the whole view does.
#[test]
fn roi_measures_what_whole_frames_do_with_gpu_extraction() {
    let Some(_ctx) = common::gpu() else { return };
    assert_same_measurements(
        "gpu",
        "paper",
        "3",
        &["render.extract=\"gpu\"", "noise.latency_frames=1"],
        Full::AsWindows,
    );
}

/// L1 swings ±25 cm along x: F1 loses F2 out of view (about 5.0 to 5.5 s)
/// and finds it again; with roi the loss and the recovery fall on the same
/// frames.
#[test]
fn roi_loses_and_finds_a_neighbour_leaving_the_view_on_the_same_frames() {
    let Some(_ctx) = common::gpu() else { return };
    let s = assert_same_measurements(
        "leaves-view",
        "paper",
        "6",
        &["leader.L1.amplitude=[0.25, 0.0]", "leader.L1.omega=[1.5, 1.5]"],
        Full::AsWindows,
    );
    // The run did lose and recover a neighbour out of view.
    assert!(s["events"]["neighbour_lost"].as_u64().unwrap() > 0, "{}", s["sight"]);
    assert!(
        s["events"]["neighbour_recovered"].as_u64().unwrap() > 0,
        "{}",
        s["sight"]
    );
    assert!(s["sight"].to_string().contains("out of view"), "{}", s["sight"]);
}

/// L1 oscillates at 1.5 times the camera rate with its velocity zero at
/// every frame: between two frames its marker jumps 2 × 3 cm (tens of
/// pixels). The margins' speed bound takes the peaks between frames, so it
/// would grow the windows to hold the jumps; the test hook
/// `--inject-roi-still 4` (L1 is robot 4 of `paper`) makes it take L1 to
/// stand still, as a tracker blind to a marker's speed would, so that the
/// marker leaves every predicted window. The full-frame fallback finds it
/// the same frame, with the measurement of a whole frame.
#[test]
fn a_marker_that_jumps_out_of_its_window_is_found_by_the_fallback_the_same_frame() {
    let Some(_ctx) = common::gpu() else { return };
    let omega = 2.0 * std::f64::consts::PI * 150.0;
    let half_pi = std::f64::consts::FRAC_PI_2;
    let s = assert_same_measurements_with(
        "jump",
        "paper",
        "1",
        &[
            &format!("leader.L1.omega=[{omega:?}, {omega:?}]"),
            &format!("leader.L1.phase=[{half_pi:?}, {half_pi:?}]"),
        ],
        &["--inject-roi-still", "4"],
        Full::AsWindows,
    );
    // Every frame L1 is away from where its velocity says: the views whose
    // merged windows do not hold both of its places fall back, and find it.
    let roi = &s["roi"];
    assert!(
        roi["fallback_views"].as_u64().unwrap() >= 20,
        "the jumps were caught: {roi}"
    );
}

/// A full view that no output keeps is rendered only where the scene's
/// markers can draw (`rendered::marker_windows`): its blobs must be the
/// whole view's bit for bit, with no colour cut by a window's edge. States
/// of `paper`, of `large` and of a `paper` whose leader L1 swings out of
/// the views, every view of each.
#[test]
fn a_full_view_rendered_at_its_markers_gives_the_whole_views_blobs() {
    use stereoservo::Scenario;
    use stereoservo::render::{WindowFidelity, stereo_frame};
    use stereoservo::rendered::marker_windows;
    use stereoservo::vision::image::ViewWindows;
    let Some(ctx) = common::gpu() else { return };
    let swinging = crate::swinging_leader();
    let cases = [
        (Scenario::paper(), 16),
        (Scenario::from_builtin("large").unwrap(), 3),
        (swinging, 12),
    ];
    let (mut views_checked, mut blobs, mut at_edge, mut pixels, mut in_windows) = (0, 0, 0, 0u64, 0u64);
    for (sc, states) in cases {
        let intr = *sc.intrinsics();
        let views = 2 * sc.followers().len();
        let (mut renderer, mut extractor) = crate::measuring(&ctx, &sc);
        for k in 0..states {
            let world = stereoservo::sim::world_at(&sc, 0.37 + 0.5 * k as f64).unwrap();
            let (scene, specs) = stereo_frame(&sc, &world);
            let whole: Vec<_> = renderer
                .render(&ctx, &scene, &specs)
                .unwrap()
                .iter()
                .map(|img| extractor.extract(&img.view(), &intr))
                .collect();
            let windows: Vec<_> = (0..views)
                .map(|v| marker_windows(&sc, &world, v).expect("every marker's reach is bounded"))
                .collect();
            // As the loop draws them: the arms outside the markers' reach
            // left out.
            renderer
                .draw_windows(&ctx, &scene, &specs, &windows, WindowFidelity::Markers)
                .unwrap();
            renderer.start_readback(&ctx, views);
            let owned: Vec<ViewWindows> = renderer
                .finish_window_readback(&ctx, |rendered| rendered.iter().map(ViewWindows::of).collect())
                .unwrap();
            for (v, (w, whole)) in owned.iter().zip(&whole).enumerate() {
                let got = extractor.extract_view(&w.view(), &intr);
                assert!(
                    got.cut.is_empty(),
                    "view {v} at t = {}: colours {:?} cut",
                    world.t,
                    got.cut
                );
                assert_eq!(&got.blobs, whole, "view {v} at t = {}", world.t);
                views_checked += 1;
                blobs += whole.len();
                at_edge += whole.iter().filter(|b| b.touches_border).count();
                pixels += (intr.width * intr.height) as u64;
                in_windows += windows[v].iter().map(|r| r.area()).sum::<u64>();
            }
        }
    }
    println!(
        "{views_checked} views, {blobs} blobs ({at_edge} at the image's edge): identical; windows hold {:.1} % of the pixels",
        100.0 * in_windows as f64 / pixels as f64
    );
    assert!(
        blobs > 400 && at_edge > 0,
        "the cases were met: {blobs} blobs, {at_edge} at the edge"
    );
    assert!(in_windows * 10 < pixels, "the windows are a small part of the views");
}
