//! The scenario file's shape, exactly: serde structs with unknown keys
//! refused and every default documented (the `paper` scenario's values).
//! Tables whose fields are already their validated form (`[noise]`,
//! `[render]`) are deserialized as those types ([`super::options`]); the
//! others are converted table by table in [`super::validate`].

use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::MarkerParams;
use super::options::{BetweenFrames, Desired, Feedback, NoiseParams, RenderOptions, VelocitySource};
use crate::estimate::{EstimatorKind, KalmanParams, Motion};
use crate::model::control::{ControllerParams, Law};
use crate::model::dynamics::PlantParams;
use crate::model::kinematics::{ArmGeometry, StereoMount};
use crate::vision::camera::Intrinsics;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawScenario {
    pub(super) name: String,
    pub(super) duration: f64,
    pub(super) dt: f64,
    pub(super) seed: u64,
    pub(super) arm: RawArm,
    pub(super) camera: RawCamera,
    pub(super) marker: RawMarker,
    pub(super) plant: RawPlant,
    pub(super) controller: RawController,
    pub(super) noise: NoiseParams,
    pub(super) render: RenderOptions,
    pub(super) metrics: RawMetrics,
    pub(super) estimator: RawEstimatorTable,
    pub(super) leader: Vec<RawLeader>,
    pub(super) follower: Vec<RawFollower>,
    pub(super) edge: Vec<RawEdge>,
}

impl Default for RawScenario {
    fn default() -> Self {
        Self {
            name: "unnamed".into(),
            duration: 20.0,
            dt: 0.001,
            seed: 0,
            arm: RawArm::default(),
            camera: RawCamera::default(),
            marker: RawMarker::default(),
            plant: RawPlant::default(),
            controller: RawController::default(),
            noise: NoiseParams::default(),
            render: RenderOptions::default(),
            metrics: RawMetrics::default(),
            estimator: RawEstimatorTable::default(),
            leader: Vec::new(),
            follower: Vec::new(),
            edge: Vec::new(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawArm {
    pub(super) l1: f64,
    pub(super) l2: f64,
}

impl Default for RawArm {
    fn default() -> Self {
        let a = ArmGeometry::default();
        Self { l1: a.l1, l2: a.l2 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawCamera {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) focal_px: f64,
    /// Principal point; default the image centre.
    pub(super) cx: Option<f64>,
    pub(super) cy: Option<f64>,
    pub(super) near: f64,
    pub(super) baseline: f64,
    pub(super) mount_behind_tip: f64,
    pub(super) mount_height: f64,
    pub(super) rate_hz: f64,
    /// Rolling shutter: seconds between one row's exposure and the next's
    /// (0: a global shutter).
    pub(super) line_time_s: f64,
    /// Brown–Conrady `[k1, k2, p1, p2, k3]` of both cameras (OpenCV's
    /// order); default none.
    pub(super) distortion: [f64; 5],
    /// The right camera's, where it differs from `distortion`.
    pub(super) distortion_right: Option<[f64; 5]>,
}

impl Default for RawCamera {
    fn default() -> Self {
        let i = Intrinsics::default();
        let m = StereoMount::default();
        Self {
            width: i.width,
            height: i.height,
            focal_px: i.focal_px,
            cx: None,
            cy: None,
            near: i.near,
            baseline: m.baseline,
            mount_behind_tip: m.behind_tip,
            mount_height: m.height,
            rate_hz: 100.0,
            line_time_s: 0.0,
            distortion: [0.0; 5],
            distortion_right: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawMarker {
    pub(super) radius: f64,
    pub(super) height: f64,
}

impl Default for RawMarker {
    fn default() -> Self {
        let m = MarkerParams::default();
        Self {
            radius: m.radius,
            height: m.height,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawPlant {
    pub(super) inertia_scale: f64,
    pub(super) viscous: f64,
    pub(super) coulomb: f64,
    pub(super) coulomb_smoothing: f64,
    pub(super) disturbance_amplitude: [f64; 2],
    pub(super) disturbance_omega: [f64; 2],
    pub(super) torque_limit: Option<f64>,
    pub(super) torque_rate_limit: Option<f64>,
    pub(super) encoder_counts_per_rev: Option<u64>,
    pub(super) encoder_noise_rad: f64,
}

impl Default for RawPlant {
    fn default() -> Self {
        let p = PlantParams::default();
        Self {
            inertia_scale: p.inertia_scale,
            viscous: p.viscous,
            coulomb: p.coulomb,
            coulomb_smoothing: p.coulomb_smoothing,
            disturbance_amplitude: p.disturbance_amplitude.into(),
            disturbance_omega: p.disturbance_omega.into(),
            torque_limit: p.torque_limit,
            torque_rate_limit: p.torque_rate_limit,
            encoder_counts_per_rev: p.encoders.counts_per_rev.map(u64::from),
            encoder_noise_rad: p.encoders.noise_rad,
        }
    }
}

/// `[controller] rbf_centres`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawRbfCentres {
    Diagonal,
    Grid,
}

/// `[controller] law` and `[[follower]] law`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawLaw {
    Paper,
    SmcIntegral,
    ComputedTorque,
    PdGravity,
    Kinematic,
    Oracle,
}

impl From<RawLaw> for Law {
    fn from(l: RawLaw) -> Law {
        match l {
            RawLaw::Paper => Law::Paper,
            RawLaw::SmcIntegral => Law::SmcIntegral,
            RawLaw::ComputedTorque => Law::ComputedTorque,
            RawLaw::PdGravity => Law::PdGravity,
            RawLaw::Kinematic => Law::Kinematic,
            RawLaw::Oracle => Law::Oracle,
        }
    }
}

/// `[controller] estimator` and `[[follower]] estimator`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawEstimator {
    Window,
    Kalman,
    Exact,
}

impl From<RawEstimator> for EstimatorKind {
    fn from(e: RawEstimator) -> EstimatorKind {
        match e {
            RawEstimator::Window => EstimatorKind::Window,
            RawEstimator::Kalman => EstimatorKind::Kalman,
            RawEstimator::Exact => EstimatorKind::Exact,
        }
    }
}

/// `[estimator]`: the `kalman` estimator's settings.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawEstimatorTable {
    /// `None`: `[noise] centroid_sigma_px`.
    pub(super) pixel_sigma_px: Option<f64>,
    pub(super) accel_sigma: f64,
    pub(super) gate_probability: f64,
    pub(super) max_position_sigma_m: f64,
    pub(super) motion: RawMotion,
}

/// `[estimator] motion`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawMotion {
    ConstantVelocity,
    ConstantAcceleration,
}

impl From<RawMotion> for Motion {
    fn from(m: RawMotion) -> Motion {
        match m {
            RawMotion::ConstantVelocity => Motion::ConstantVelocity,
            RawMotion::ConstantAcceleration => Motion::ConstantAcceleration,
        }
    }
}

impl Default for RawEstimatorTable {
    fn default() -> Self {
        let k = KalmanParams::default();
        Self {
            pixel_sigma_px: None,
            accel_sigma: k.accel_sigma,
            gate_probability: k.gate_probability,
            max_position_sigma_m: k.max_position_sigma_m,
            motion: match k.motion {
                Motion::ConstantVelocity => RawMotion::ConstantVelocity,
                Motion::ConstantAcceleration => RawMotion::ConstantAcceleration,
            },
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawRbfInput {
    Q,
    Qdot,
    QdotR,
    QddotR,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawController {
    pub(super) law: RawLaw,
    /// The baselines' gains; `None`: the default, and a law-specific key
    /// set for a law no follower runs is refused.
    pub(super) smc_ki: Option<f64>,
    pub(super) ct_kd: Option<f64>,
    pub(super) pd_kp: Option<f64>,
    pub(super) pd_kd: Option<f64>,
    pub(super) lambda: f64,
    pub(super) kv: f64,
    pub(super) gamma: f64,
    pub(super) eta: f64,
    pub(super) rbf: bool,
    pub(super) rbf_nodes: usize,
    pub(super) rbf_width: f64,
    pub(super) rbf_centre_span: [f64; 2],
    pub(super) rbf_inputs: Vec<RawRbfInput>,
    pub(super) rbf_centres: RawRbfCentres,
    pub(super) rbf_weight_bound: f64,
    pub(super) rbf_sigma: f64,
    pub(super) damping_threshold: f64,
    pub(super) damping_max: f64,
    /// `None`: the camera period.
    pub(super) accel_filter_s: Option<f64>,
    pub(super) between_frames: BetweenFrames,
    pub(super) desired: Desired,
    pub(super) feedback: Feedback,
    pub(super) velocity: VelocitySource,
    /// `None`: `window`, or `exact` with `velocity = "exact"`.
    pub(super) estimator: Option<RawEstimator>,
    pub(super) lost_hold_s: f64,
    pub(super) velocity_window_s: f64,
}

impl Default for RawController {
    fn default() -> Self {
        let c = ControllerParams::default();
        Self {
            law: RawLaw::Paper,
            smc_ki: None,
            ct_kd: None,
            pd_kp: None,
            pd_kd: None,
            lambda: c.lambda,
            kv: c.kv,
            gamma: c.gamma,
            eta: c.rbf.eta,
            rbf: c.use_rbf,
            rbf_nodes: c.rbf.nodes,
            rbf_width: c.rbf.width,
            rbf_centre_span: c.rbf.centre_span,
            rbf_inputs: vec![RawRbfInput::Q, RawRbfInput::Qdot],
            rbf_centres: RawRbfCentres::Grid,
            rbf_weight_bound: c.rbf.weight_bound,
            rbf_sigma: c.rbf.sigma,
            damping_threshold: c.damping.threshold,
            damping_max: c.damping.max,
            accel_filter_s: None,
            between_frames: BetweenFrames::Hold,
            desired: Desired::Taught,
            feedback: Feedback::Measured,
            velocity: VelocitySource::Estimated,
            estimator: None,
            lost_hold_s: 0.5,
            velocity_window_s: 0.5,
        }
    }
}

/// `[metrics]`: what the run's statistics are taken over.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawMetrics {
    /// `[t0, t1]` or `[t0]` (to the end), s; `None`: the second half of
    /// the run.
    pub(super) window: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawElbow {
    Up,
    Down,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLeader {
    pub(super) id: Spanned<String>,
    pub(super) base: [f64; 2],
    pub(super) tip0: [f64; 2],
    #[serde(default = "default_elbow")]
    pub(super) elbow: RawElbow,
    #[serde(default = "default_amplitude")]
    pub(super) amplitude: [f64; 2],
    #[serde(default = "default_omega")]
    pub(super) omega: [f64; 2],
    #[serde(default)]
    pub(super) phase: [f64; 2],
}

pub(super) fn default_elbow() -> RawElbow {
    RawElbow::Up
}
pub(super) fn default_amplitude() -> [f64; 2] {
    [0.03, 0.04]
}
pub(super) fn default_omega() -> [f64; 2] {
    [0.30, 0.15]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFollower {
    pub(super) id: Spanned<String>,
    pub(super) tip0: [f64; 2],
    pub(super) q0_deg: [f64; 2],
    /// `None`: `[controller] law`.
    #[serde(default)]
    pub(super) law: Option<RawLaw>,
    /// `None`: `[controller] estimator`.
    #[serde(default)]
    pub(super) estimator: Option<RawEstimator>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEdge {
    pub(super) from: Spanned<String>,
    pub(super) to: Spanned<String>,
    #[serde(default = "default_weight")]
    pub(super) weight: f64,
}

pub(super) fn default_weight() -> f64 {
    1.0
}
