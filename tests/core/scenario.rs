//! Scenarios changed by dotted key (`--set`, `Scenario::with_set`): every
//! key the file has can be addressed, a value set to what the file holds
//! changes nothing, and a bad value is refused with the file's own message
//! and the override named.

use stereoservo::Scenario;

use crate::common::{PAPER, replaced};

/// Every `key = value` of paper.toml with its dotted path: tables by name,
/// `[[leader]]` and `[[follower]]` entries by id, `[[edge]]` by position.
fn dotted_keys() -> Vec<(String, String)> {
    let (mut table, mut entry, mut edges) = (String::new(), String::new(), 0);
    let mut keys = Vec::new();
    for line in PAPER.lines() {
        let line = line.split('#').next().unwrap().trim();
        if let Some(name) = line.strip_prefix("[[").and_then(|l| l.strip_suffix("]]")) {
            table = name.to_string();
            entry.clear();
            if name == "edge" {
                edges += 1;
                entry = edges.to_string();
            }
        } else if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            table = name.to_string();
            entry.clear();
        } else if let Some((key, value)) = line.split_once('=') {
            let (key, value) = (key.trim(), value.trim());
            if key == "id" {
                entry = value.trim_matches('"').to_string();
                continue;
            }
            let path = [table.as_str(), entry.as_str(), key]
                .iter()
                .filter(|p| !p.is_empty())
                .cloned()
                .collect::<Vec<_>>()
                .join(".");
            keys.push((path, value.to_string()));
        }
    }
    keys
}

#[test]
fn every_key_of_the_paper_set_to_its_own_value_changes_nothing() {
    let paper = Scenario::paper();
    let keys = dotted_keys();
    assert!(keys.len() > 60, "{} keys", keys.len());
    assert!(keys.iter().any(|(k, _)| k == "leader.L2.omega"));
    assert!(keys.iter().any(|(k, _)| k == "edge.9.to"));
    for (key, value) in &keys {
        let same = paper
            .with_set(key, value)
            .unwrap_or_else(|e| panic!("{key} = {value}: {e}"));
        assert_eq!(format!("{same:?}"), format!("{paper:?}"), "{key} = {value}");
    }
}

#[test]
fn a_set_value_gives_the_scenario_the_edited_file_gives() {
    for (key, value, from, to) in [
        ("noise.latency_frames", "2", "latency_frames = 0", "latency_frames = 2"),
        ("camera.width", "800", "width = 640", "width = 800"),
        ("controller.kv", "30.0", "kv = 50.0", "kv = 30.0"),
        (
            "leader.L1.omega",
            "[0.2, 0.1]",
            "omega = [0.30, 0.15]",
            "omega = [0.2, 0.1]",
        ),
        ("render.extract", "gpu", "extract = \"auto\"", "extract = \"gpu\""),
    ] {
        let set = Scenario::paper().with_set(key, value).unwrap();
        let file = Scenario::from_toml(&replaced(PAPER, from, to), "edited.toml").unwrap();
        assert_eq!(format!("{set:?}"), format!("{file:?}"), "{key}");
    }
}

#[test]
fn a_bad_override_is_refused_with_the_message_a_file_gets() {
    for (key, value, from, to) in [
        ("noise.drop_prob", "1.5", "drop_prob = 0.0", "drop_prob = 1.5"),
        ("arm.l1", "-0.46", "l1 = 0.46", "l1 = -0.46"),
        (
            "camera.mount_behind_tip",
            "0.8",
            "mount_behind_tip = 0.30",
            "mount_behind_tip = 0.8",
        ),
        ("render.msaa", "3", "msaa = 4", "msaa = 3"),
    ] {
        let set = Scenario::paper().with_set(key, value).unwrap_err();
        let file = Scenario::from_toml(&replaced(PAPER, from, to), "edited.toml").unwrap_err();
        assert_eq!(set.exit_code(), 2);
        let (set, file) = (set.to_string(), file.to_string());
        let rule = file.split_once(": ").unwrap().1;
        assert!(set.ends_with(rule), "{set} vs {file}");
        assert!(set.contains(&format!("--set {key}={value}")), "{set}");
    }
    for (key, value, needle) in [
        ("noise.jitter", "1.0", "unknown field `jitter`"),
        ("follower.F9.q0_deg", "[0, 0]", "no [[follower]] entry `F9`"),
        ("noise", "1", "is a table, not a value"),
        ("dt", "0.0015", "whole number of `dt` steps"),
        ("plant.torque_limit", "0", "`plant.torque_limit` must be > 0"),
        (
            "plant.torque_rate_limit",
            "nan",
            "`plant.torque_rate_limit` must be a finite number",
        ),
        (
            "controller.accel_filter_s",
            "-0.01",
            "`controller.accel_filter_s` must be ≥ 0",
        ),
    ] {
        let err = Scenario::paper().with_set(key, value).unwrap_err();
        assert_eq!(err.exit_code(), 2, "{err}");
        let text = err.to_string();
        assert!(text.contains(needle) && text.contains(key), "{key}: {text}");
    }
}
