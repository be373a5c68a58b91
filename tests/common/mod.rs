//! Helpers shared by the test crates (`tests/core`, `tests/gpu`,
//! `tests/cli`): the GPU context, the CLI runner, scenario text edits and
//! overrides, and output readers. Not every crate uses every helper.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

use nalgebra::Vector2;
use rand::Rng;
use stereoservo::Scenario;
use stereoservo::render::GpuContext;
use stereoservo::world::WorldSnapshot;

/// The `paper` scenario's source, the reference every edit starts from.
pub const PAPER: &str = include_str!("../../scenarios/paper.toml");

/// The GPU context, or `None` with a clear message when this machine has no
/// adapter. Under `CI=true` a missing adapter fails the test instead: CI
/// machines have Mesa's llvmpipe, so its absence is a broken setup.
pub fn gpu() -> Option<Arc<GpuContext>> {
    match GpuContext::new() {
        Ok(ctx) => Some(Arc::new(ctx)),
        Err(e) if std::env::var("CI").as_deref() == Ok("true") => panic!("CI=true and no GPU adapter: {e}"),
        Err(e) => {
            eprintln!("GPU TEST NOT RUN: {e}");
            None
        }
    }
}

/// The `stereoservo` binary with `args`.
pub fn stereoservo(args: &[&str]) -> Output {
    stereoservo_with_env(args, &[])
}

/// The `stereoservo` binary with `args` and extra environment variables.
pub fn stereoservo_with_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stereoservo"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("the binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `text` with the first `from` replaced by `to` (which must be there).
pub fn replaced(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "no {from:?} to replace");
    text.replacen(from, to, 1)
}

/// `paper.toml` with `(line start, replacement line)` edits.
pub fn edited(edits: &[(&str, &str)]) -> String {
    let mut out = String::new();
    for line in PAPER.lines() {
        match edits.iter().find(|(start, _)| line.starts_with(start)) {
            Some((_, new)) => out.push_str(new),
            None => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `scenario` with dotted keys set, as `--set KEY=VALUE` does.
pub fn with(scenario: &Scenario, sets: &[(&str, &str)]) -> Scenario {
    let overrides: Vec<_> = sets
        .iter()
        .map(|(k, v)| stereoservo::scenario::Override::parse_set(&format!("{k}={v}")).unwrap())
        .collect();
    scenario.with_overrides(&overrides).unwrap()
}

/// The `paper` scenario with dotted keys set.
pub fn paper_with(sets: &[(&str, &str)]) -> Scenario {
    with(&Scenario::paper(), sets)
}

/// A run's summary.json.
pub fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// `run` with `args` (after `run --quiet --no-mcap --out DIR`): per
/// follower its id, final containment error (m) and whether it ends in
/// the hull.
pub fn run_containment(args: &[&str]) -> Vec<(String, f64, bool)> {
    let dir = tempfile::tempdir().unwrap();
    let mut all = vec!["run", "--quiet", "--no-mcap", "--out", dir.path().to_str().unwrap()];
    all.extend_from_slice(args);
    let o = stereoservo(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    summary(dir.path())["followers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["id"].as_str().unwrap().to_string(),
                f["final_containment_error_m"].as_f64().unwrap(),
                f["hull_entry_time_s"].is_number(),
            )
        })
        .collect()
}

/// `check` on scenario `text`: exit 2, the file named, no panic, and every
/// needle in the message.
pub fn refused(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "bad.toml", text);
    let o = stereoservo(&["check", "--scenario", path.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains("bad.toml"), "the file is not named: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from: {err}");
    }
}

/// The paper's robots with every follower's joints moved by up to
/// ±`spread` rad from their start and the leaders at a random time.
pub fn random_world(sc: &Scenario, rng: &mut impl Rng, spread: f64) -> WorldSnapshot {
    let followers: Vec<_> = sc
        .followers()
        .iter()
        .map(|f| {
            (
                f.q0 + Vector2::new(rng.random_range(-spread..spread), rng.random_range(-spread..spread)),
                Vector2::zeros(),
            )
        })
        .collect();
    let t = rng.random_range(0.0..20.0);
    let leader_q: Vec<_> = sc
        .leaders()
        .iter()
        .map(|l| l.trajectory.joint_angles(sc.arm(), t).unwrap())
        .collect();
    WorldSnapshot::new(sc, t, &followers, &leader_q)
}
