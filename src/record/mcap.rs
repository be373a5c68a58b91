//! run.mcap: a Foxglove-ready log (zstd chunks, Foxglove's well-known
//! schemas in protobuf from the `foxglove` crate). Log time is simulated
//! time in nanoseconds, so the same seed writes the same bytes.
//!
//! Topics, per follower F: `/F/left/image`, `/F/right/image`
//! (foxglove.RawImage, rgb8, every Nth camera frame), `/F/left/calibration`,
//! `/F/right/calibration` (foxglove.CameraCalibration: K, and P of the
//! rectified pair, the right camera's with Tx = −f B), `/F/state`
//! ([`FollowerState`]), `/F/features` ([`NeighbourFeatures`]),
//! `/F/estimate/N` ([`NeighbourEstimate`], where the scenario names an
//! estimator), `/F/law`
//! ([`LawDiagnostics`], for a law with diagnostics); and `/tf`
//! (foxglove.FrameTransforms: world → R_base → R_link1 → R_link2 for every
//! robot R, R_link2 → F_left → F_right for the followers), `/scene`
//! (foxglove.SceneUpdate: links, markers in their colours, the leaders'
//! hull, the containment targets) and `/events` (foxglove.Log).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    CameraCalibration, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Log, Point3, Pose,
    Quaternion, RawImage, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3 as FVec3,
};
use foxglove::{Channel, Context, McapWriter, McapWriterHandle, PartialMetadata};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};

use crate::error::{Error, Result};
use crate::model::hull::convex_hull;
use crate::model::kinematics;
use crate::render::scene::{LINK_HEIGHT, LINK_WIDTH, marker_colour};
use crate::scenario::Scenario;
use crate::sim::{Event, EventKind, MeasurementSet, Sample};
use crate::vision::camera::project_stereo;
use crate::vision::image::Image;
use crate::world::WorldSnapshot;

/// `/F/state`: one follower's controller at a camera frame.
#[derive(Debug, Clone, Default, foxglove::Encode)]
pub struct FollowerState {
    /// Simulated time, s.
    pub t: f64,
    /// Joint angles (rad), velocities (rad/s), torques (N·m).
    pub q: [f64; 2],
    pub qdot: [f64; 2],
    pub tau: [f64; 2],
    /// Sliding surface s (11).
    pub s: [f64; 2],
    /// Target features m = (x1, y, σ), desired m_d, error e = m_d − m (px).
    pub m: [f64; 3],
    pub m_d: [f64; 3],
    pub e: [f64; 3],
    /// σ of the target point, px.
    pub sigma: f64,
    /// V_o: the target point's velocity in the left camera frame, m/s.
    pub v_o: [f64; 3],
    /// Tip position (m) and its distance to the containment target (m).
    pub tip: [f64; 2],
    pub containment_error: f64,
    /// ‖Ŵ‖ of the RBF network.
    pub rbf_weight_norm: f64,
}

/// `/F/law`: the diagnostics of a follower's law at a camera frame (only
/// for laws that have any).
#[derive(Debug, Clone, Default, foxglove::Encode)]
pub struct LawDiagnostics {
    /// Simulated time, s.
    pub t: f64,
    pub law: String,
    pub names: Vec<String>,
    pub values: Vec<f64>,
}

/// `/F/features`: per neighbour, the measured and the true (x1, x2, y), px
/// (NaN where not measured or not in view).
#[derive(Debug, Clone, Default, foxglove::Encode)]
pub struct NeighbourFeatures {
    pub neighbours: Vec<String>,
    pub measured_x1: Vec<f64>,
    pub measured_x2: Vec<f64>,
    pub measured_y: Vec<f64>,
    pub true_x1: Vec<f64>,
    pub true_x2: Vec<f64>,
    pub true_y: Vec<f64>,
}

/// `/F/estimate/N`: the follower's estimate of neighbour N at a camera
/// frame beside its truth, world frame (where the scenario names an
/// estimator; NaN where there is no estimate).
#[derive(Debug, Clone, Default, foxglove::Encode)]
pub struct NeighbourEstimate {
    /// Simulated time, s.
    pub t: f64,
    pub estimator: String,
    /// Estimated position, m, and velocity, m/s.
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    /// The 6 × 6 covariance of (position, velocity), row by row (empty for
    /// an estimator that keeps none).
    pub covariance: Vec<f64>,
    pub true_position: Vec<f64>,
    pub true_velocity: Vec<f64>,
    /// eᵀ P⁻¹ e (NaN without a covariance).
    pub nees: f64,
}

struct FollowerChannels {
    left: Channel<RawImage>,
    right: Channel<RawImage>,
    left_calibration: Channel<CameraCalibration>,
    right_calibration: Channel<CameraCalibration>,
    state: Channel<FollowerState>,
    features: Channel<NeighbourFeatures>,
    /// `/F/law`, for a law with diagnostics: the channel, the law's name
    /// and the diagnostics' names.
    law: Option<(Channel<LawDiagnostics>, &'static str, &'static [&'static str])>,
    /// `/F/estimate/N` per neighbour, where the scenario names an
    /// estimator, with the estimator's name.
    estimates: Vec<Channel<NeighbourEstimate>>,
    estimator: &'static str,
}

/// Streams a run into `run.mcap.partial`; [`McapRecorder::finish`] closes
/// it and gives it its final name (also after a failed run).
pub struct McapRecorder {
    /// run.mcap and its partial name; `None` when the channels only go
    /// to a live view.
    file: Option<(PathBuf, PathBuf)>,
    writer: Option<McapWriterHandle<BufWriter<File>>>,
    followers: Vec<FollowerChannels>,
    tf: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    events: Channel<Log>,
    image_every: usize,
    /// The simulated time at which the open chunk is closed and written
    /// out, s: every whole second, so a killed run loses at most about a
    /// second of messages (`stereoservo recover` reads the chunks on disk).
    flush_at_s: f64,
    /// Kept so the channels stay registered while the writer lives.
    _context: Arc<Context>,
}

fn at(t: f64) -> PartialMetadata {
    PartialMetadata::with_log_time(nanos(t))
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn stamp(t: f64) -> Option<Timestamp> {
    let n = nanos(t);
    Some(Timestamp::new((n / 1_000_000_000) as u32, (n % 1_000_000_000) as u32))
}

fn v3(x: f64, y: f64, z: f64) -> Option<FVec3> {
    Some(FVec3 { x, y, z })
}

/// Rotation about z by `angle`.
fn yaw(angle: f64) -> Option<Quaternion> {
    let h = 0.5 * angle;
    Some(Quaternion {
        x: 0.0,
        y: 0.0,
        z: h.sin(),
        w: h.cos(),
    })
}

fn colour([r, g, b]: [u8; 3], a: f64) -> Option<Color> {
    Some(Color {
        r: r as f64 / 255.0,
        g: g as f64 / 255.0,
        b: b as f64 / 255.0,
        a,
    })
}

/// Target uncompressed size of one MCAP chunk.
const MCAP_CHUNK_BYTES: u64 = 16 << 20;
/// Simulated seconds between chunks closed on purpose (the most a kill
/// loses of run.mcap).
const FLUSH_EVERY_S: f64 = 1.0;

impl McapRecorder {
    pub fn create(path: &Path, scenario: &Scenario, image_every: usize) -> Result<Self> {
        Self::with_context(Some(path), scenario, image_every, Context::new())
    }

    /// The channels in `context` (which a live view may also serve),
    /// written to `path` if given.
    pub fn with_context(
        path: Option<&Path>,
        scenario: &Scenario,
        image_every: usize,
        context: Arc<Context>,
    ) -> Result<Self> {
        // Chunks of 16 MiB: with mcap's default 1 MiB every 1.2 MB RawImage
        // closed a chunk of its own, and the chunk indexes the summary needs
        // (kept in memory to the end) grew by 1.4 MB per simulated minute
        // of a rendered run; 16 MiB holds a dozen images per chunk.
        let options = foxglove::McapWriteOptions::new()
            .compression(Some(foxglove::McapCompression::Zstd))
            .chunk_size(Some(MCAP_CHUNK_BYTES))
            .profile("");
        let file = path.map(|p| (p.to_path_buf(), super::partial_path(p)));
        let writer = match &file {
            Some((_, tmp)) => Some({
                // A killed run's leftover: the directory is this run's
                // (record::lock), and the writer only creates a new file.
                let _ = std::fs::remove_file(tmp);
                McapWriter::with_options(options)
                    .context(&context)
                    .create_new_buffered_file(tmp)
                    .map_err(|e| Error::io(tmp, std::io::Error::other(e.to_string())))?
            }),
            None => None,
        };
        let channel = |topic: String| context.channel_builder(topic);
        let followers = scenario
            .followers()
            .iter()
            .enumerate()
            .map(|(i, f)| FollowerChannels {
                left: channel(format!("/{}/left/image", f.id)).build(),
                right: channel(format!("/{}/right/image", f.id)).build(),
                left_calibration: channel(format!("/{}/left/calibration", f.id)).build(),
                right_calibration: channel(format!("/{}/right/calibration", f.id)).build(),
                state: channel(format!("/{}/state", f.id)).build(),
                features: channel(format!("/{}/features", f.id)).build(),
                law: (!f.law.diagnostic_names().is_empty()).then(|| {
                    (
                        channel(format!("/{}/law", f.id)).build(),
                        f.law.name(),
                        f.law.diagnostic_names(),
                    )
                }),
                estimates: if scenario.logs_estimates() {
                    scenario
                        .graph()
                        .neighbours(i)
                        .map(|(j, _)| channel(format!("/{}/estimate/{}", f.id, scenario.robot_id(j))).build())
                        .collect()
                } else {
                    Vec::new()
                },
                estimator: f.estimator.name(),
            })
            .collect();
        Ok(Self {
            file,
            writer,
            followers,
            tf: channel("/tf".into()).build(),
            scene: channel("/scene".into()).build(),
            events: channel("/events".into()).build(),
            image_every: image_every.max(1),
            flush_at_s: FLUSH_EVERY_S,
            _context: context.clone(),
        })
    }

    /// Transforms, scene, features, and every Nth frame the images.
    pub fn camera_frame(
        &mut self,
        index: usize,
        scenario: &Scenario,
        world: &WorldSnapshot,
        set: &MeasurementSet,
        images: &[Image],
    ) {
        let t = world.t;
        self.tf.log_with_meta(&transforms(scenario, world), at(t));
        self.scene.log_with_meta(&scene(scenario, world), at(t));
        let stereo = scenario.stereo();
        for (i, ch) in self.followers.iter().enumerate() {
            let mut msg = NeighbourFeatures::default();
            let cam = world.cameras[i];
            for nm in &set.followers[i] {
                msg.neighbours.push(scenario.robot_id(nm.robot).to_string());
                let (x1, x2, y) = nm
                    .observation
                    .map_or((f64::NAN, f64::NAN, f64::NAN), |o| (o.x1, o.x2, o.y));
                msg.measured_x1.push(x1);
                msg.measured_x2.push(x2);
                msg.measured_y.push(y);
                let truth = project_stereo(scenario.intrinsics(), &stereo, &cam, &world.robots[nm.robot].marker);
                let (x1, x2, y) = truth.map_or((f64::NAN, f64::NAN, f64::NAN), |o| (o.x1, o.x2, o.y));
                msg.true_x1.push(x1);
                msg.true_x2.push(x2);
                msg.true_y.push(y);
            }
            ch.features.log_with_meta(&msg, at(t));
            if index.is_multiple_of(self.image_every) && images.len() >= 2 * (i + 1) {
                for (side, img, calib) in [
                    ("left", &images[2 * i], &ch.left_calibration),
                    ("right", &images[2 * i + 1], &ch.right_calibration),
                ] {
                    let frame_id = format!("{}_{side}", scenario.followers()[i].id);
                    let channel = if side == "left" { &ch.left } else { &ch.right };
                    channel.log_with_meta(&raw_image(img, &frame_id, t), at(t));
                    calib.log_with_meta(&calibration(scenario, &frame_id, side == "right", t), at(t));
                }
            }
        }
    }

    /// `/F/state` of every follower.
    pub fn sample(&mut self, sample: &Sample) {
        for (ch, f) in self.followers.iter().zip(sample.followers) {
            let msg = FollowerState {
                t: sample.t,
                q: f.q.into(),
                qdot: f.qdot.into(),
                tau: f.tau.into(),
                s: f.s.into(),
                m: f.m.into(),
                m_d: f.m_d.into(),
                e: f.e.into(),
                sigma: f.m[2],
                v_o: f.v_o.into(),
                tip: f.tip.into(),
                containment_error: f.containment_error,
                rbf_weight_norm: f.rbf_weight_norm,
            };
            ch.state.log_with_meta(&msg, at(sample.t));
            if let Some((channel, law, names)) = &ch.law {
                let msg = LawDiagnostics {
                    t: sample.t,
                    law: law.to_string(),
                    names: names.iter().map(|n| n.to_string()).collect(),
                    values: f.diagnostics.clone(),
                };
                channel.log_with_meta(&msg, at(sample.t));
            }
            for (channel, e) in ch.estimates.iter().zip(&f.estimates) {
                let msg = NeighbourEstimate {
                    t: sample.t,
                    estimator: ch.estimator.to_string(),
                    position: e.position.as_slice().to_vec(),
                    velocity: e.velocity.as_slice().to_vec(),
                    covariance: e.covariance.map_or(Vec::new(), |p| p.transpose().as_slice().to_vec()),
                    true_position: e.true_position.as_slice().to_vec(),
                    true_velocity: e.true_velocity.as_slice().to_vec(),
                    nees: crate::sim::nees(e),
                };
                channel.log_with_meta(&msg, at(sample.t));
            }
        }
        if sample.t >= self.flush_at_s {
            self.flush_at_s = (sample.t / FLUSH_EVERY_S).floor() * FLUSH_EVERY_S + FLUSH_EVERY_S;
            if let Some(w) = &self.writer
                && let Err(e) = w.flush()
            {
                // finish() reports a writer that failed for good.
                log::warn!("run.mcap: closing a chunk at t = {:.3} s: {e}", sample.t);
            }
        }
    }

    /// `/events`: one foxglove.Log per event, at its time.
    pub fn event(&mut self, e: &Event) {
        let level = match e.kind {
            EventKind::NeighbourLost
            | EventKind::NeighbourDropped
            | EventKind::NoTarget
            | EventKind::FrameDropped
            | EventKind::TorqueSaturated => 3,
            _ => 2,
        };
        let msg = Log {
            timestamp: stamp(e.t),
            level,
            message: format!("{:?}: {}", e.kind, e.detail),
            name: e.follower.clone(),
            file: String::new(),
            line: 0,
        };
        self.events.log_with_meta(&msg, at(e.t));
    }

    /// Closes the file and gives it its final name.
    pub fn finish(mut self) -> Result<()> {
        self.close()
    }

    fn close(&mut self) -> Result<()> {
        if let (Some(w), Some((path, tmp))) = (self.writer.take(), &self.file) {
            w.close()
                .map_err(|e| Error::io(tmp, std::io::Error::other(e.to_string())))?;
            std::fs::rename(tmp, path).map_err(|e| Error::io(path, e))?;
        }
        Ok(())
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

fn raw_image(img: &Image, frame_id: &str, t: f64) -> RawImage {
    let rgb: Vec<u8> = img.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    RawImage {
        timestamp: stamp(t),
        frame_id: frame_id.into(),
        width: img.width,
        height: img.height,
        encoding: "rgb8".into(),
        step: 3 * img.width,
        data: rgb.into(),
    }
}

fn calibration(sc: &Scenario, frame_id: &str, right: bool, t: f64) -> CameraCalibration {
    let i = sc.intrinsics();
    let (f, cx, cy) = (i.focal_px, i.cx, i.cy);
    let tx = if right { -f * sc.mount().baseline } else { 0.0 };
    CameraCalibration {
        timestamp: stamp(t),
        frame_id: frame_id.into(),
        width: i.width,
        height: i.height,
        distortion_model: "plumb_bob".into(),
        // The true lens the images were taken through, OpenCV's order.
        d: sc.lens()[usize::from(right)].to_array().to_vec(),
        k: vec![f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![f, 0.0, cx, tx, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

/// world → base → link1 → link2 for every robot; link2 → left → right
/// camera for every follower, from the model's camera poses. A link
/// frame's x axis runs along the link; joint angles are from the downward
/// vertical, so link 1's yaw is q1 − π/2.
fn transforms(sc: &Scenario, world: &WorldSnapshot) -> FrameTransforms {
    let t = world.t;
    let tf = |parent: String, child: String, translation, rotation| FrameTransform {
        timestamp: stamp(t),
        parent_frame_id: parent,
        child_frame_id: child,
        translation,
        rotation,
    };
    let mut out = Vec::new();
    for (k, r) in world.robots.iter().enumerate() {
        let id = sc.robot_id(k);
        out.push(tf(
            "world".into(),
            format!("{id}_base"),
            v3(r.base[0], r.base[1], 0.0),
            yaw(0.0),
        ));
        out.push(tf(
            format!("{id}_base"),
            format!("{id}_link1"),
            v3(0.0, 0.0, 0.0),
            yaw(r.q[0] - std::f64::consts::FRAC_PI_2),
        ));
        out.push(tf(
            format!("{id}_link1"),
            format!("{id}_link2"),
            v3(sc.arm().l1, 0.0, 0.0),
            yaw(r.q[1]),
        ));
        if k < sc.followers().len() {
            // The cameras come from the model's camera pose (one source of
            // geometry): link2 → left = (world → link2)⁻¹ (world → left).
            let link2 = Isometry3::from_parts(
                Translation3::new(r.base[0], r.base[1], 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), r.q[0] - std::f64::consts::FRAC_PI_2),
            ) * Isometry3::translation(sc.arm().l1, 0.0, 0.0)
                * Isometry3::rotation(Vector3::z() * r.q[1]);
            let left = world.cameras[k];
            let right = left.right_of(sc.mount().baseline);
            let left_in_link2 = link2.inverse() * world_from_cam(&left);
            let right_in_left = world_from_cam(&left).inverse() * world_from_cam(&right);
            out.push(tf(
                format!("{id}_link2"),
                format!("{id}_left"),
                iso_t(&left_in_link2),
                iso_r(&left_in_link2),
            ));
            out.push(tf(
                format!("{id}_left"),
                format!("{id}_right"),
                iso_t(&right_in_left),
                iso_r(&right_in_left),
            ));
        }
    }
    FrameTransforms { transforms: out }
}

/// A camera pose as the isometry camera → world.
fn world_from_cam(pose: &kinematics::CameraPose) -> Isometry3<f64> {
    let r = Rotation3::from_matrix_unchecked(pose.cam_from_world.transpose());
    Isometry3::from_parts(
        Translation3::from(pose.origin),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn iso_t(i: &Isometry3<f64>) -> Option<FVec3> {
    v3(i.translation.x, i.translation.y, i.translation.z)
}

fn iso_r(i: &Isometry3<f64>) -> Option<Quaternion> {
    let q = i.rotation.quaternion();
    Some(Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    })
}

fn scene(sc: &Scenario, world: &WorldSnapshot) -> SceneUpdate {
    let t = world.t;
    let grey = Some(Color {
        r: 0.62,
        g: 0.62,
        b: 0.62,
        a: 1.0,
    });
    let mut entities = Vec::new();
    for (k, r) in world.robots.iter().enumerate() {
        let elbow = kinematics::elbow(sc.arm(), &r.base, &r.q);
        let tip = Vector2::new(r.marker[0], r.marker[1]);
        let cubes = [(r.base, elbow), (elbow, tip)]
            .iter()
            .map(|(a, b)| {
                let d = b - a;
                let mid = 0.5 * (a + b);
                CubePrimitive {
                    pose: Some(Pose {
                        position: v3(mid[0], mid[1], 0.0),
                        orientation: yaw(d[1].atan2(d[0])),
                    }),
                    size: v3(d.norm(), LINK_WIDTH, LINK_HEIGHT),
                    color: grey,
                }
            })
            .collect();
        let d = 2.0 * sc.marker().radius;
        entities.push(SceneEntity {
            timestamp: stamp(t),
            frame_id: "world".into(),
            id: sc.robot_id(k).to_string(),
            frame_locked: false,
            cubes,
            spheres: vec![SpherePrimitive {
                pose: Some(Pose {
                    position: v3(r.marker[0], r.marker[1], r.marker[2]),
                    orientation: yaw(0.0),
                }),
                size: v3(d, d, d),
                color: colour(marker_colour(k), 1.0),
            }],
            ..Default::default()
        });
    }
    let m = sc.followers().len();
    let leaders: Vec<Vector2<f64>> = world.robots[m..].iter().map(|r| r.marker.xy()).collect();
    let hull = convex_hull(&leaders);
    let targets: Vec<Point3> = sc
        .graph()
        .containment_targets(&leaders)
        .iter()
        .map(|p| Point3 {
            x: p[0],
            y: p[1],
            z: 0.05,
        })
        .collect();
    entities.push(SceneEntity {
        timestamp: stamp(t),
        frame_id: "world".into(),
        id: "leaders_hull".into(),
        lines: vec![LinePrimitive {
            r#type: 1, // LINE_LOOP
            pose: Some(Pose {
                position: v3(0.0, 0.0, 0.0),
                orientation: yaw(0.0),
            }),
            thickness: 0.003,
            scale_invariant: false,
            points: hull
                .iter()
                .map(|p| Point3 {
                    x: p[0],
                    y: p[1],
                    z: 0.05,
                })
                .collect(),
            color: colour([255, 255, 255], 1.0),
            colors: Vec::new(),
            indices: Vec::new(),
        }],
        spheres: targets
            .iter()
            .enumerate()
            .map(|(i, p)| SpherePrimitive {
                pose: Some(Pose {
                    position: v3(p.x, p.y, p.z),
                    orientation: yaw(0.0),
                }),
                size: v3(0.01, 0.01, 0.002),
                color: colour(marker_colour(i), 0.6),
            })
            .collect(),
        ..Default::default()
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}
