//! Outputs: run.mcap read back (schemas, counts, pixels against the PNG
//! frames, /tf against the model's camera pose), an MCAP left by a run that
//! failed halfway, and the figures.

use std::collections::BTreeMap;

use foxglove::Decode;
use foxglove::messages::{FrameTransforms, RawImage};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use stereoservo::Scenario;
use stereoservo::model::kinematics::left_camera_pose;

use crate::common::{self, stereoservo};

struct Read {
    topic: String,
    schema: String,
    schema_encoding: String,
    encoding: String,
    log_time: u64,
    data: Vec<u8>,
}

fn read_mcap(path: &std::path::Path) -> Vec<Read> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .expect("a valid MCAP file")
        .map(|m| {
            let m = m.expect("every message reads back");
            let schema = m.channel.schema.as_ref().expect("every channel has a schema");
            Read {
                topic: m.channel.topic.clone(),
                schema: schema.name.clone(),
                schema_encoding: schema.encoding.clone(),
                encoding: m.channel.message_encoding.clone(),
                log_time: m.log_time,
                data: m.data.to_vec(),
            }
        })
        .collect()
}

fn isometry(t: &foxglove::messages::FrameTransform) -> Isometry3<f64> {
    let p = t.translation.as_ref().unwrap();
    let q = t.rotation.as_ref().unwrap();
    Isometry3::from_parts(
        Translation3::new(p.x, p.y, p.z),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

#[test]
fn run_mcap_round_trips_images_transforms_and_counts() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = stereoservo(&[
        "run",
        "--duration",
        "0.3",
        "--frames",
        "--image-every",
        "5",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let messages = read_mcap(&out.join("run.mcap"));
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for m in &messages {
        assert_eq!(m.encoding, "protobuf", "{}", m.topic);
        assert_eq!(m.schema_encoding, "protobuf", "{}", m.topic);
        let expected_schema = match m.topic.as_str() {
            "/tf" => "foxglove.FrameTransforms",
            "/scene" => "foxglove.SceneUpdate",
            "/events" => "foxglove.Log",
            t if t.ends_with("/image") => "foxglove.RawImage",
            t if t.ends_with("/calibration") => "foxglove.CameraCalibration",
            t if t.ends_with("/state") => "followerstate.FollowerState",
            t if t.ends_with("/features") => "neighbourfeatures.NeighbourFeatures",
            t => panic!("unexpected topic {t}"),
        };
        assert_eq!(m.schema, expected_schema, "{}", m.topic);
        *counts.entry(m.topic.as_str()).or_default() += 1;
    }
    // 31 camera frames (t = 0 … 0.3 s at 100 Hz); images every 5th: 7.
    for f in ["F1", "F2", "F3", "F4"] {
        assert_eq!(counts[format!("/{f}/state").as_str()], 31);
        assert_eq!(counts[format!("/{f}/features").as_str()], 31);
        for side in ["left", "right"] {
            assert_eq!(counts[format!("/{f}/{side}/image").as_str()], 7);
            assert_eq!(counts[format!("/{f}/{side}/calibration").as_str()], 7);
        }
    }
    assert_eq!(counts["/tf"], 31);
    assert_eq!(counts["/scene"], 31);
    // Images share chunks (one chunk per image would make the in-memory
    // chunk index of a long run grow without need): 56 images of 1.2 MB in
    // chunks of 16 MiB.
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(
        summary.chunk_indexes.len() <= 6,
        "{} chunks",
        summary.chunk_indexes.len()
    );

    // The first F1 left image is the first PNG frame, pixel for pixel.
    let first = messages.iter().find(|m| m.topic == "/F1/left/image").unwrap();
    assert_eq!(first.log_time, 0);
    let raw = RawImage::decode(first.data.as_slice()).unwrap();
    let png = stereoservo::record::png::read_png(&out.join("frames/F1_left_000000.png")).unwrap();
    assert_eq!(
        (raw.width, raw.height, raw.encoding.as_str(), raw.step),
        (png.width, png.height, "rgb8", 3 * png.width)
    );
    let png_rgb: Vec<u8> = png.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    assert!(
        raw.data.as_ref() == png_rgb.as_slice(),
        "RawImage pixels differ from the PNG frame"
    );

    // /tf at t = 0: world → F1_base → F1_link1 → F1_link2 → F1_left is the
    // model's left camera pose.
    let tf = FrameTransforms::decode(messages.iter().find(|m| m.topic == "/tf").unwrap().data.as_slice()).unwrap();
    let chain = ["F1_base", "F1_link1", "F1_link2", "F1_left"];
    let mut pose = Isometry3::identity();
    let mut parent = "world".to_string();
    for child in chain {
        let t = tf
            .transforms
            .iter()
            .find(|t| t.parent_frame_id == parent && t.child_frame_id == child)
            .unwrap_or_else(|| panic!("no {parent} → {child}"));
        pose *= isometry(t);
        parent = child.to_string();
    }
    let sc = Scenario::paper();
    let f1 = &sc.followers()[0];
    let model = left_camera_pose(sc.arm(), sc.mount(), &f1.base, &f1.q0);
    assert!(
        (pose.translation.vector - model.origin).norm() < 1e-9,
        "{:?} vs {:?}",
        pose.translation,
        model.origin
    );
    // Rows of R_B^C are the camera axes in the world: columns of world_from_cam.
    let world_from_cam = pose.rotation.to_rotation_matrix().into_inner();
    assert!((world_from_cam.transpose() - model.cam_from_world).abs().max() < 1e-9);
    let right = tf.transforms.iter().find(|t| t.child_frame_id == "F1_right").unwrap();
    assert!((isometry(right).translation.vector - Vector3::new(sc.mount().baseline, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn a_run_that_fails_halfway_leaves_a_readable_mcap_up_to_the_failure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = stereoservo(&[
        "run",
        "--measure",
        "analytic",
        "--duration",
        "1",
        "--inject-nan-at",
        "0.5",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("F1 at t = 0.5000 s: torque τ is not finite"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed", "the summary says the run did not complete");
    assert!(!out.join("run.mcap.partial").exists());
    let messages = read_mcap(&out.join("run.mcap"));
    let last = messages.iter().map(|m| m.log_time).max().unwrap();
    assert_eq!(last, 500_000_000, "the last message is the failure time");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 50, "frames 0 … 0.49 s");
}

#[test]
fn figures_exist_decode_have_their_size_and_are_not_blank() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = stereoservo(&[
        "run",
        "--measure",
        "analytic",
        "--duration",
        "5",
        "--no-mcap",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.join("run.mcap").exists(), "--no-mcap writes none");
    for f in [
        "fig4_trajectories",
        "fig5_positions",
        "fig6_pseudo_depth",
        "fig7_image_errors",
        "fig8_torques",
    ] {
        let img = stereoservo::record::png::read_png(&out.join("plots").join(format!("{f}.png"))).unwrap();
        assert_eq!((img.width, img.height), (1000, 700), "{f}");
        let inked = img
            .rgba
            .chunks_exact(4)
            .filter(|p| p[0] < 200 || p[1] < 200 || p[2] < 200)
            .count();
        let colours: std::collections::BTreeSet<[u8; 3]> =
            img.rgba.chunks_exact(4).map(|p| [p[0], p[1], p[2]]).collect();
        assert!(
            inked > 5000 && colours.len() > 20,
            "{f} looks blank: {inked} inked pixels, {} colours",
            colours.len()
        );
        let svg = std::fs::read_to_string(out.join("plots").join(format!("{f}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("width=\"1000\"") && svg.contains("<polyline"),
            "{f}.svg"
        );
    }
}

/// A law's diagnostics are columns of timeseries.csv, its name is in
/// summary.json, and a law or law key that does not fit is exit 2.
#[test]
fn the_law_shows_in_the_outputs_and_bad_laws_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = stereoservo(&[
        "run",
        "--measure",
        "analytic",
        "--duration",
        "0.5",
        "--quiet",
        "--set",
        "follower.F2.law=smc_integral",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|c| *c == "F2_integral_s1")
        .expect("F2's diagnostics");
    assert!(!header.contains(&"F1_integral_s1"), "F1 runs the paper's law");
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last.len(), header.len());
    assert!(last[col].parse::<f64>().unwrap().abs() > 0.0);
    let summary = common::summary(&out);
    let laws: Vec<&str> = summary["followers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["law"].as_str().unwrap())
        .collect();
    assert_eq!(laws, ["paper", "smc_integral", "paper", "paper"]);
    assert!(summary["followers"][1]["l2_gain"].is_null());
    let law: Vec<Read> = read_mcap(&out.join("run.mcap"))
        .into_iter()
        .filter(|m| m.topic.ends_with("/law"))
        .collect();
    assert!(
        law.iter().all(|m| m.topic == "/F2/law"),
        "only F2's law has diagnostics"
    );
    assert_eq!(law.len(), 51, "one message per camera frame of 0.5 s");
    assert!(law[0].schema.ends_with("LawDiagnostics"), "{}", law[0].schema);
    // The message carries the law's and the diagnostics' names as text.
    let text = String::from_utf8_lossy(&law[50].data);
    assert!(
        text.contains("smc_integral") && text.contains("integral_s2"),
        "{text:?}"
    );
    common::refused(
        &common::PAPER.replace("q0_deg = [240.0, -150.0]", "q0_deg = [240.0, -150.0]\nlaw = \"lqr\""),
        &["lqr", "pd_gravity"],
    );
    common::refused(
        &common::PAPER.replace("[controller]\n", "[controller]\nct_kd = 800.0\n"),
        &["`controller.ct_kd` is a gain of law `computed_torque`, which no follower runs (laws run: paper)"],
    );
}
