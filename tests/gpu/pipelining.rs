//! Pipelined frames: with `[noise] latency_frames` ≥ 1 the loop draws frame
//! k + 1 while frame k is read and measured (`[render] pipelined`, on by
//! default). That must change nothing but the speed: the same time series,
//! summary, image sequences and MCAP messages as an unpipelined run, for
//! the CPU extractor with every random model on (pixel noise, centroid
//! jitter, frame drops, whose random streams are consumed in frame order)
//! and for the GPU extraction.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use stereoservo::Scenario;
use stereoservo::rendered::Rendered;
use stereoservo::sim::{Measurement, world_at};

use crate::common::{self, edited};

/// `stereoservo run` of scenario text `toml` into `dir/name`, with `args`.
fn run_with(dir: &Path, name: &str, toml: &str, args: &[&str]) -> (std::process::Output, PathBuf) {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, toml).unwrap();
    let out = dir.join(name);
    let mut all = vec!["run", "--quiet"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--scenario", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    (common::stereoservo(&all), out)
}

/// A 1 s run with image sequences (every 10th frame) that must succeed.
fn run(dir: &Path, name: &str, toml: &str) -> PathBuf {
    let (o, out) = run_with(dir, name, toml, &["--duration", "1", "--frames", "--image-every", "10"]);
    assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    out
}

fn summary_json(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// summary.json without what depends on the machine (timing, memory) and
/// the region-of-interest counts (a pipelined frame's windows are
/// predicted a frame further ahead, so they differ, never the
/// measurements: tests `roi`).
fn summary(out: &Path) -> serde_json::Value {
    let mut s = summary_json(out);
    let map = s.as_object_mut().unwrap();
    map.remove("timing");
    map.remove("memory");
    map.remove("roi");
    s
}

/// Every MCAP message as (topic, log time, bytes), sorted: a pipelined run
/// logs a frame's messages one frame later in wall time, so the order
/// across topics may differ, never a message.
fn mcap_messages(out: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect();
    messages.sort();
    messages
}

fn frame_files(out: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(out.join("frames"))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// Runs the edited scenario pipelined and not, and compares every output.
fn assert_same_outputs(name: &str, edits: &[(&str, &str)]) {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let mut unpipelined_edits = edits.to_vec();
    unpipelined_edits.push(("pipelined", "pipelined = false"));
    let a = run(dir, &format!("{name}-pipelined"), &edited(edits));
    let b = run(dir, &format!("{name}-unpipelined"), &edited(&unpipelined_edits));
    let series = std::fs::read(a.join("timeseries.csv")).unwrap();
    assert!(series.len() > 10_000, "{name}: a time series was written");
    assert!(
        series == std::fs::read(b.join("timeseries.csv")).unwrap(),
        "{name}: pipelined and unpipelined runs wrote different timeseries.csv"
    );
    let (sa, sb) = (summary(&a), summary(&b));
    assert_eq!(sa, sb, "{name}: the summaries differ");
    let frames_rendered = |out: &Path| summary_json(out)["timing"]["frames_rendered"].as_u64().unwrap();
    assert_eq!(frames_rendered(&a), 101, "{name}: every frame taken was measured");
    assert_eq!(frames_rendered(&b), 101);
    let (fa, fb) = (frame_files(&a), frame_files(&b));
    assert!(fa.len() >= 9 * 11, "{name}: {} frame files", fa.len());
    assert!(fa == fb, "{name}: the image sequences differ");
    let (ma, mb) = (mcap_messages(&a), mcap_messages(&b));
    assert!(!ma.is_empty());
    assert!(ma == mb, "{name}: run.mcap holds different messages");
    println!(
        "{name}: {} bytes of time series, {} frame files, {} MCAP messages, identical",
        series.len(),
        fa.len(),
        ma.len()
    );
}

#[test]
fn pipelined_and_unpipelined_runs_give_the_same_outputs_with_every_random_model_on() {
    assert_same_outputs(
        "noisy",
        &[
            ("latency_frames", "latency_frames = 2"),
            ("pixel_sigma", "pixel_sigma = 3.0"),
            ("centroid_sigma_px", "centroid_sigma_px = 0.2"),
            ("drop_prob", "drop_prob = 0.1"),
        ],
    );
}

#[test]
fn pipelined_and_unpipelined_runs_give_the_same_outputs_with_gpu_extraction() {
    assert_same_outputs(
        "gpu",
        &[
            ("latency_frames", "latency_frames = 1"),
            ("extract", "extract = \"gpu\""),
        ],
    );
}

/// Frames in flight come back in the order they were taken, each with its
/// own time and world, and measure what a frame measured alone does.
#[test]
fn frames_in_flight_are_collected_in_order_with_their_own_time() {
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    let worlds: Vec<_> = [0.0, 2.5, 5.0].iter().map(|&t| world_at(&sc, t).unwrap()).collect();
    let alone: Vec<_> = worlds
        .iter()
        .map(|w| Rendered::new(ctx.clone(), &sc).unwrap().measure(&sc, w).unwrap())
        .collect();
    let mut m = Rendered::new(ctx, &sc).unwrap();
    assert_eq!(m.max_in_flight(), 2);
    m.submit(&sc, worlds[0].clone()).unwrap();
    m.submit(&sc, worlds[1].clone()).unwrap();
    assert_eq!(m.in_flight(), 2);
    let first = m.collect(&sc).unwrap().unwrap();
    m.submit(&sc, worlds[2].clone()).unwrap();
    let second = m.collect(&sc).unwrap().unwrap();
    let third = m.collect(&sc).unwrap().unwrap();
    assert!(m.collect(&sc).unwrap().is_none());
    assert_eq!(m.frames_rendered(), 3);
    for (k, got) in [first, second, third].into_iter().enumerate() {
        assert_eq!(got.world, worlds[k], "frame {k} comes back with its own world");
        assert_eq!(got.set.t, worlds[k].t, "frame {k} keeps its time stamp");
        assert_eq!(got.set, alone[k], "frame {k} measures what it measures alone");
    }
}

/// A GPU lost with a frame in flight fails the run as an unpipelined one
/// does: exit 1 naming the fault, no panic, every output finished.
#[test]
fn a_gpu_lost_with_a_frame_in_flight_fails_cleanly() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = run_with(
        dir.path(),
        "latency1",
        &edited(&[("latency_frames", "latency_frames = 1")]),
        &["--duration", "0.3", "--inject-gpu-loss-at", "0.1"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("device lost") && !err.contains("panicked"), "{err}");
    let s = summary_json(&out);
    assert_eq!(s["status"], "failed");
    assert_eq!(s["ended_at_s"], 0.1);
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "run.mcap is finished");
}
