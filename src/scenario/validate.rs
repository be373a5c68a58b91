//! Raw tables → their validated form, one table at a time (`TryFrom` for
//! the tables that stand alone), then the checks that span tables, the
//! robots and the graph (which need the file's lines to name an entry).
//! [`Validator::validate`] is the one way to a [`Scenario`].

use nalgebra::Vector2;
use toml::Spanned;

use super::options::{Extraction, MetricsWindow};
use super::raw::{
    RawArm, RawCamera, RawController, RawElbow, RawEstimatorTable, RawMarker, RawPlant, RawRbfCentres, RawRbfInput,
    RawScenario,
};
use super::{Belief, Follower, Leader, MarkerParams, Scenario};
use crate::error::{Error, Result};
use crate::estimate::{EstimatorKind, EstimatorParams, KalmanParams, MIN_PIXEL_SIGMA_PX};
use crate::model::control::{BaselineGains, ControllerParams, Law, RbfInput};
use crate::model::dynamics::PlantParams;
use crate::model::graph::{Edge, Graph, GraphError};
use crate::model::kinematics::{ArmGeometry, ElbowBranch, StereoMount, tip};
use crate::model::leaders::LeaderTrajectory;
use crate::model::rbf::{RbfCentres, RbfParams};
use crate::model::stereo::Damping;
use crate::vision::camera::Intrinsics;
use crate::vision::lens::{Distortion, check_monotonic};
use crate::vision::rolling::RollingShutter;

/// Upper bounds that keep a typo from asking for days of work or memory.
pub(super) const MAX_CONTROL_STEPS: f64 = 1e9;
pub(super) const MAX_IMAGE_SIDE: u32 = 32768;
/// The containment weights −L1⁻¹L2 are a dense solve, O(n³): 1000
/// followers validate in 0.2 s, while `check` of 4000 ran for minutes.
const MAX_ROBOTS: usize = 1024;
const MAX_RBF_NODES: usize = 4096;

pub(super) fn finite(key: &str, values: &[f64]) -> Result<(), String> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(format!("`{key}` must be a finite number, got {v}")),
        None => Ok(()),
    }
}

pub(super) fn positive(key: &str, v: f64) -> Result<(), String> {
    finite(key, &[v])?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(format!("`{key}` must be > 0, got {v}"))
    }
}

pub(super) fn non_negative(key: &str, v: f64) -> Result<(), String> {
    finite(key, &[v])?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(format!("`{key}` must be ≥ 0, got {v}"))
    }
}

impl TryFrom<&RawArm> for ArmGeometry {
    type Error = String;
    fn try_from(a: &RawArm) -> Result<Self, String> {
        positive("arm.l1", a.l1)?;
        positive("arm.l2", a.l2)?;
        Ok(ArmGeometry { l1: a.l1, l2: a.l2 })
    }
}

/// The longest line time accepted, s: the motion over a readout is
/// linearised, and a row a millisecond (0.64 s for 640 rows) is far past
/// any sensor. A readout longer than the camera period is accepted
/// (30 µs × 639 rows = 19 ms at `paper`'s 100 Hz): consecutive frames'
/// rows then overlap in time, which a sensor streaming at that rate cannot
/// do, but each row's own time is all the model needs.
pub(super) const MAX_LINE_TIME_S: f64 = 1e-3;

/// The `[camera]` table: the intrinsics, the mast and the frame rate.
pub(super) struct Camera {
    pub intrinsics: Intrinsics,
    /// The true lenses, left and right.
    pub lens: [Distortion; 2],
    pub mount: StereoMount,
    /// Frames per second.
    pub rate_hz: f64,
    /// The rolling shutter, if the rows are not exposed together.
    pub rolling_shutter: Option<RollingShutter>,
}

impl TryFrom<&RawCamera> for Camera {
    type Error = String;
    fn try_from(c: &RawCamera) -> Result<Self, String> {
        for (key, side) in [("camera.width", c.width), ("camera.height", c.height)] {
            if side == 0 || side > MAX_IMAGE_SIDE {
                return Err(format!("`{key}` must be in 1..={MAX_IMAGE_SIDE} px, got {side}"));
            }
        }
        positive("camera.focal_px", c.focal_px)?;
        positive("camera.near", c.near)?;
        positive("camera.baseline", c.baseline)?;
        positive("camera.mount_behind_tip", c.mount_behind_tip)?;
        finite("camera.mount_height", &[c.mount_height])?;
        positive("camera.rate_hz", c.rate_hz)?;
        non_negative("camera.line_time_s", c.line_time_s)?;
        if c.line_time_s > MAX_LINE_TIME_S {
            return Err(format!(
                "`camera.line_time_s` must be at most {MAX_LINE_TIME_S} s (a row a millisecond), got {}",
                c.line_time_s
            ));
        }
        let mut intrinsics = Intrinsics::centred(c.width, c.height, c.focal_px);
        intrinsics.near = c.near;
        if let Some(cx) = c.cx {
            finite("camera.cx", &[cx])?;
            intrinsics.cx = cx;
        }
        if let Some(cy) = c.cy {
            finite("camera.cy", &[cy])?;
            intrinsics.cy = cy;
        }
        let left = checked_lens("camera.distortion", &intrinsics, c.distortion)?;
        let right = match c.distortion_right {
            Some(d) => checked_lens("camera.distortion_right", &intrinsics, d)?,
            None => left,
        };
        Ok(Camera {
            intrinsics,
            lens: [left, right],
            mount: StereoMount {
                behind_tip: c.mount_behind_tip,
                height: c.mount_height,
                baseline: c.baseline,
            },
            rate_hz: c.rate_hz,
            rolling_shutter: RollingShutter::new(c.line_time_s, c.height),
        })
    }
}

/// A lens `key` gives, refused where a coefficient is not finite or the
/// mapping is not monotonic over the image (vision::lens::check_monotonic).
pub(super) fn checked_lens(key: &str, intr: &Intrinsics, c: [f64; 5]) -> Result<Distortion, String> {
    finite(key, &c)?;
    let lens = Distortion::from_array(c);
    check_monotonic(intr, &lens).map_err(|e| format!("`{key}` = {c:?}: {e}"))?;
    Ok(lens)
}

impl TryFrom<&RawMarker> for MarkerParams {
    type Error = String;
    fn try_from(m: &RawMarker) -> Result<Self, String> {
        positive("marker.radius", m.radius)?;
        finite("marker.height", &[m.height])?;
        Ok(MarkerParams {
            radius: m.radius,
            height: m.height,
        })
    }
}

/// The fewest counts per revolution an encoder may have: a quarter turn
/// per count already leaves nothing to servo on.
const MIN_ENCODER_COUNTS: u64 = 4;

impl TryFrom<&RawPlant> for PlantParams {
    type Error = String;
    fn try_from(p: &RawPlant) -> Result<Self, String> {
        positive("plant.inertia_scale", p.inertia_scale)?;
        non_negative("plant.viscous", p.viscous)?;
        non_negative("plant.coulomb", p.coulomb)?;
        positive("plant.coulomb_smoothing", p.coulomb_smoothing)?;
        finite("plant.disturbance_amplitude", &p.disturbance_amplitude)?;
        finite("plant.disturbance_omega", &p.disturbance_omega)?;
        for (key, limit) in [
            ("plant.torque_limit", p.torque_limit),
            ("plant.torque_rate_limit", p.torque_rate_limit),
        ] {
            if let Some(v) = limit {
                positive(key, v)?;
            }
        }
        let counts_per_rev = match p.encoder_counts_per_rev {
            Some(n) if !(MIN_ENCODER_COUNTS..=u64::from(u32::MAX)).contains(&n) => {
                return Err(format!(
                    "`plant.encoder_counts_per_rev` must be in {MIN_ENCODER_COUNTS}..={}, got {n}",
                    u32::MAX
                ));
            }
            n => n.map(|n| n as u32),
        };
        non_negative("plant.encoder_noise_rad", p.encoder_noise_rad)?;
        Ok(PlantParams {
            inertia_scale: p.inertia_scale,
            viscous: p.viscous,
            coulomb: p.coulomb,
            coulomb_smoothing: p.coulomb_smoothing,
            disturbance_amplitude: p.disturbance_amplitude.into(),
            disturbance_omega: p.disturbance_omega.into(),
            torque_limit: p.torque_limit,
            torque_rate_limit: p.torque_rate_limit,
            encoders: crate::model::encoder::EncoderParams {
                counts_per_rev,
                noise_rad: p.encoder_noise_rad,
            },
        })
    }
}

/// The `[controller]` table: the gains, and how the loop feeds the law.
pub(super) struct Controller {
    pub params: ControllerParams,
    pub between_frames: super::BetweenFrames,
    pub desired: super::Desired,
    pub feedback: super::Feedback,
    pub velocity: super::VelocitySource,
    pub lost_hold_s: f64,
    pub velocity_window_s: f64,
    /// The estimator `[controller] estimator` names (or `exact`, where
    /// `velocity = "exact"`), and whether it was named at all.
    pub estimator: EstimatorKind,
    pub estimator_named: bool,
}

/// The law-specific keys of `[controller]`, the law each belongs to, and
/// whether the file sets it.
fn law_keys(k: &RawController) -> [(&'static str, Law, bool); 4] {
    [
        ("controller.smc_ki", Law::SmcIntegral, k.smc_ki.is_some()),
        ("controller.ct_kd", Law::ComputedTorque, k.ct_kd.is_some()),
        ("controller.pd_kp", Law::PdGravity, k.pd_kp.is_some()),
        ("controller.pd_kd", Law::PdGravity, k.pd_kd.is_some()),
    ]
}

impl Controller {
    /// The table, its q̈_r filter defaulting to one `camera_period` (s).
    fn from_raw(k: &RawController, camera_period: f64) -> Result<Self, String> {
        let accel_filter_s = k.accel_filter_s.unwrap_or(camera_period);
        positive("controller.lambda", k.lambda)?;
        positive("controller.kv", k.kv)?;
        positive("controller.gamma", k.gamma)?;
        non_negative("controller.eta", k.eta)?;
        positive("controller.rbf_width", k.rbf_width)?;
        finite("controller.rbf_centre_span", &k.rbf_centre_span)?;
        positive("controller.rbf_weight_bound", k.rbf_weight_bound)?;
        non_negative("controller.rbf_sigma", k.rbf_sigma)?;
        non_negative("controller.damping_threshold", k.damping_threshold)?;
        non_negative("controller.damping_max", k.damping_max)?;
        non_negative("controller.accel_filter_s", accel_filter_s)?;
        non_negative("controller.lost_hold_s", k.lost_hold_s)?;
        positive("controller.velocity_window_s", k.velocity_window_s)?;
        let defaults = BaselineGains::default();
        let gain = |key: &str, v: Option<f64>, default: f64| -> Result<f64, String> {
            let v = v.unwrap_or(default);
            positive(key, v)?;
            Ok(v)
        };
        let baseline = BaselineGains {
            ki: gain("controller.smc_ki", k.smc_ki, defaults.ki)?,
            kd: gain("controller.ct_kd", k.ct_kd, defaults.kd)?,
            kp: gain("controller.pd_kp", k.pd_kp, defaults.kp)?,
            pd_kd: gain("controller.pd_kd", k.pd_kd, defaults.pd_kd)?,
        };
        if k.rbf_nodes == 0 || k.rbf_nodes > MAX_RBF_NODES {
            return Err(format!(
                "`controller.rbf_nodes` must be in 1..={MAX_RBF_NODES}, got {}",
                k.rbf_nodes
            ));
        }
        if k.rbf_inputs.is_empty() {
            return Err("`controller.rbf_inputs` must name at least one input".into());
        }
        let rbf = RbfParams {
            nodes: k.rbf_nodes,
            centres: match k.rbf_centres {
                RawRbfCentres::Diagonal => RbfCentres::Diagonal,
                RawRbfCentres::Grid => RbfCentres::Grid,
            },
            // Each input is a pair, one value per joint.
            inputs: 2 * k.rbf_inputs.len(),
            width: k.rbf_width,
            centre_span: k.rbf_centre_span,
            eta: k.eta,
            weight_bound: k.rbf_weight_bound,
            sigma: k.rbf_sigma,
        };
        match rbf.node_count() {
            Some(n) if n <= MAX_RBF_NODES => {}
            n => {
                return Err(format!(
                    "`controller.rbf_centres = \"grid\"` with {} levels over {} input coordinates is {} nodes; at most \
                     {MAX_RBF_NODES} are allowed (fewer `rbf_nodes` or `rbf_inputs`)",
                    rbf.nodes,
                    rbf.inputs,
                    n.map_or("more than 2^64".to_string(), |n| n.to_string())
                ));
            }
        }
        let params = ControllerParams {
            lambda: k.lambda,
            kv: k.kv,
            gamma: k.gamma,
            rbf,
            rbf_inputs: k
                .rbf_inputs
                .iter()
                .map(|i| match i {
                    RawRbfInput::Q => RbfInput::JointOffset,
                    RawRbfInput::Qdot => RbfInput::JointVelocity,
                    RawRbfInput::QdotR => RbfInput::ReferenceVelocity,
                    RawRbfInput::QddotR => RbfInput::ReferenceAcceleration,
                })
                .collect(),
            use_rbf: k.rbf,
            damping: Damping {
                threshold: k.damping_threshold,
                max: k.damping_max,
            },
            accel_filter_s,
            baseline,
        };
        let estimator = match (k.velocity, k.estimator.map(EstimatorKind::from)) {
            (super::VelocitySource::Exact, Some(e)) if e != EstimatorKind::Exact => {
                return Err(format!(
                    "`controller.velocity = \"exact\"` is `controller.estimator = \"exact\"`, but \
                     `controller.estimator` is \"{}\": give one of the two",
                    e.name()
                ));
            }
            (super::VelocitySource::Exact, _) => EstimatorKind::Exact,
            (_, e) => e.unwrap_or_default(),
        };
        Ok(Controller {
            params,
            estimator,
            estimator_named: k.estimator.is_some(),
            between_frames: k.between_frames,
            desired: k.desired,
            feedback: k.feedback,
            velocity: k.velocity,
            lost_hold_s: k.lost_hold_s,
            velocity_window_s: k.velocity_window_s,
        })
    }
}

/// The `[estimator]` table, the believed pixel noise defaulting to `[noise]
/// centroid_sigma_px` (px) and floored at the extractor's own error.
fn kalman_params(t: &RawEstimatorTable, centroid_sigma_px: f64) -> Result<KalmanParams, String> {
    if let Some(s) = t.pixel_sigma_px {
        non_negative("estimator.pixel_sigma_px", s)?;
    }
    positive("estimator.accel_sigma", t.accel_sigma)?;
    positive("estimator.max_position_sigma_m", t.max_position_sigma_m)?;
    finite("estimator.gate_probability", &[t.gate_probability])?;
    if !(t.gate_probability > 0.0 && t.gate_probability < 1.0) {
        return Err(format!(
            "`estimator.gate_probability` must be in (0, 1), got {}",
            t.gate_probability
        ));
    }
    Ok(KalmanParams {
        pixel_sigma_px: t.pixel_sigma_px.unwrap_or(centroid_sigma_px).max(MIN_PIXEL_SIGMA_PX),
        accel_sigma: t.accel_sigma,
        gate_probability: t.gate_probability,
        max_position_sigma_m: t.max_position_sigma_m,
        motion: t.motion.into(),
    })
}

/// Validation of one scenario source: `src` (for line numbers) named
/// `file` in errors.
pub(super) struct Validator<'a> {
    pub src: &'a str,
    pub file: &'a str,
}

/// Robot ids in the paper's order (followers, then leaders), with the
/// spans that name their lines.
type Ids<'r> = Vec<(&'r Spanned<String>, &'static str)>;

impl Validator<'_> {
    fn err(&self, line: Option<usize>, message: impl Into<String>) -> Error {
        Error::ScenarioInvalid {
            file: self.file.into(),
            line,
            message: message.into(),
        }
    }

    /// A table's own error, which names its key rather than a line.
    fn table<T>(&self, checked: Result<T, String>) -> Result<T> {
        checked.map_err(|message| self.err(None, message))
    }

    fn line_of<T>(&self, s: &Spanned<T>) -> Option<usize> {
        let offset = s.span().start.min(self.src.len());
        Some(self.src[..offset].matches('\n').count() + 1)
    }

    pub fn validate(&self, raw: RawScenario) -> Result<Scenario> {
        self.table(check_time(raw.duration, raw.dt))?;
        let arm = self.table(ArmGeometry::try_from(&raw.arm))?;
        let camera = self.table(Camera::try_from(&raw.camera))?;
        self.table(check_camera_on_arm(&camera, &arm, raw.dt))?;
        let marker = self.table(MarkerParams::try_from(&raw.marker))?;
        if marker.height >= camera.mount.height {
            return Err(self.err(
                None,
                format!(
                    "`marker.height` ({} m) must be below `camera.mount_height` ({} m): the cameras look down on the markers",
                    marker.height, camera.mount.height
                ),
            ));
        }
        let plant = self.table(PlantParams::try_from(&raw.plant))?;
        let controller = self.table(Controller::from_raw(&raw.controller, 1.0 / camera.rate_hz))?;
        self.table(raw.noise.check(1.0 / camera.rate_hz))?;
        if raw.noise.centroid_sigma_distance_m <= marker.radius {
            return Err(self.err(
                None,
                format!(
                    "`noise.centroid_sigma_distance_m` ({} m) must be more than `marker.radius` ({} m): it is the distance of the marker whose image `centroid_sigma_px` is stated for",
                    raw.noise.centroid_sigma_distance_m, marker.radius
                ),
            ));
        }
        let believed = raw.noise.believed_mount(&camera.mount);
        if believed.behind_tip <= 0.0 || believed.height <= marker.height {
            let [dz_d, dz_l] = raw.noise.camera_offset_error_m;
            return Err(self.err(
                None,
                format!(
                    "`noise.camera_offset_error_m` = [{dz_d}, {dz_l}] m puts the believed cameras at Ẑ_d = {} m behind the tip and ẑ_L = {} m above the arm plane: Ẑ_d must be positive and ẑ_L above the markers ({} m)",
                    believed.behind_tip, believed.height, marker.height
                ),
            ));
        }
        let assumed_lens = match raw.noise.assumed_distortion {
            Some(c) => {
                let d = self.table(checked_lens("noise.assumed_distortion", &camera.intrinsics, c))?;
                [d, d]
            }
            None => camera.lens,
        };
        self.table(raw.render.check(MAX_IMAGE_SIDE))?;
        let kalman = self.table(kalman_params(&raw.estimator, raw.noise.centroid_sigma_px))?;
        let metrics_window = match &raw.metrics.window {
            Some(values) => self.table(MetricsWindow::from_values(values))?,
            None => MetricsWindow::SecondHalf,
        };
        let ids = self.ids(&raw)?;
        let followers = self.followers(&raw, &arm, controller.estimator)?;
        if raw.controller.velocity == super::VelocitySource::Exact
            && let Some(f) = followers.iter().find(|f| f.estimator != EstimatorKind::Exact)
        {
            return Err(self.err(
                None,
                format!(
                    "follower {}: `estimator = \"{}\"` with `controller.velocity = \"exact\"`, which gives every \
                     follower the `exact` estimator",
                    f.id,
                    f.estimator.name()
                ),
            ));
        }
        let estimator_named = controller.estimator_named || raw.follower.iter().any(|f| f.estimator.is_some());
        self.check_law_keys(&raw.controller, &followers)?;
        let leaders = self.leaders(&raw, &arm)?;
        self.check_starts_apart(&ids, &arm, &followers, &leaders, marker.radius)?;
        let graph = self.graph(&raw, &ids)?;
        let scenario = Scenario {
            name: raw.name,
            duration: raw.duration,
            dt: raw.dt,
            seed: raw.seed,
            arm,
            intrinsics: camera.intrinsics,
            lens: camera.lens,
            belief: Belief::new(&camera.intrinsics, assumed_lens, &arm, &camera.mount, &raw.noise),
            mount: camera.mount,
            camera_rate_hz: camera.rate_hz,
            rolling_shutter: camera.rolling_shutter,
            marker,
            plant,
            controller: controller.params,
            between_frames: controller.between_frames,
            desired: controller.desired,
            feedback: controller.feedback,
            velocity: controller.velocity,
            lost_hold_s: controller.lost_hold_s,
            estimator: EstimatorParams {
                window_s: controller.velocity_window_s,
                kalman,
            },
            estimator_named,
            noise: raw.noise,
            render: raw.render,
            metrics_window,
            followers,
            leaders,
            graph,
            source: super::Source {
                text: self.src.to_string(),
                label: self.file.to_string(),
            },
        };
        if scenario.render.extract == Extraction::Gpu && scenario.uses_lens_model() {
            return Err(self.err(
                None,
                "`render.extract` = \"gpu\" measures blobs in the image plane, not through a lens: with \
                 `camera.distortion`, `noise.assumed_distortion` or `noise.principal_point_error` use \"cpu\" or \"auto\""
                    .to_string(),
            ));
        }
        Ok(scenario)
    }

    /// Every robot's id, checked for being printable and unique.
    fn ids<'r>(&self, raw: &'r RawScenario) -> Result<Ids<'r>> {
        if raw.follower.is_empty() {
            return Err(self.err(None, "the scenario has no [[follower]]"));
        }
        if raw.leader.is_empty() {
            return Err(self.err(None, "the scenario has no [[leader]]: containment needs at least one"));
        }
        if raw.follower.len() + raw.leader.len() > MAX_ROBOTS {
            return Err(self.err(
                None,
                format!(
                    "{} robots; at most {MAX_ROBOTS} are allowed",
                    raw.follower.len() + raw.leader.len()
                ),
            ));
        }
        let ids: Ids<'r> = (raw.follower.iter().map(|f| (&f.id, "follower")))
            .chain(raw.leader.iter().map(|l| (&l.id, "leader")))
            .collect();
        for (k, (id, kind)) in ids.iter().enumerate() {
            let name = id.get_ref();
            if name.trim().is_empty() || name.chars().any(|c| c.is_control()) {
                return Err(self.err(
                    self.line_of(id),
                    format!("{kind} id {name:?} must be a non-empty printable name"),
                ));
            }
            if let Some((first, _)) = ids[..k].iter().find(|(other, _)| other.get_ref() == name) {
                return Err(self.err(
                    self.line_of(id),
                    format!(
                        "duplicate id `{name}` (first used on line {})",
                        self.line_of(first).unwrap_or(0)
                    ),
                ));
            }
        }
        Ok(ids)
    }

    /// `[[follower]]`: the base is derived as tip0 − FK(q0) (docs/design.md §3).
    fn followers(&self, raw: &RawScenario, arm: &ArmGeometry, estimator: EstimatorKind) -> Result<Vec<Follower>> {
        raw.follower
            .iter()
            .map(|f| {
                let id = f.id.get_ref();
                self.table(finite(&format!("follower {id}: tip0"), &f.tip0))?;
                self.table(finite(&format!("follower {id}: q0_deg"), &f.q0_deg))?;
                let q0 = Vector2::new(f.q0_deg[0].to_radians(), f.q0_deg[1].to_radians());
                let base = Vector2::from(f.tip0) - tip(arm, &Vector2::zeros(), &q0);
                Ok(Follower {
                    id: id.clone(),
                    base,
                    q0,
                    law: f.law.unwrap_or(raw.controller.law).into(),
                    estimator: f.estimator.map_or(estimator, EstimatorKind::from),
                })
            })
            .collect()
    }

    /// A law's gain set where no follower runs that law is a mistake (a
    /// typo of the law, or a gain meant for another): refused.
    fn check_law_keys(&self, k: &RawController, followers: &[Follower]) -> Result<()> {
        for (key, law, set) in law_keys(k) {
            if set && !followers.iter().any(|f| f.law == law) {
                let mut laws_run: Vec<&str> = followers.iter().map(|f| f.law.name()).collect();
                laws_run.sort_unstable();
                laws_run.dedup();
                return Err(self.err(
                    None,
                    format!(
                        "`{key}` is a gain of law `{}`, which no follower runs (laws run: {})",
                        law.name(),
                        laws_run.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `[[leader]]`, each within the arm's reach for the whole run.
    fn leaders(&self, raw: &RawScenario, arm: &ArmGeometry) -> Result<Vec<Leader>> {
        raw.leader
            .iter()
            .map(|l| {
                let id = l.id.get_ref();
                for (key, v) in [
                    ("base", &l.base),
                    ("tip0", &l.tip0),
                    ("amplitude", &l.amplitude),
                    ("omega", &l.omega),
                    ("phase", &l.phase),
                ] {
                    self.table(finite(&format!("leader {id}: {key}"), v))?;
                }
                let trajectory = LeaderTrajectory {
                    base: l.base.into(),
                    tip0: l.tip0.into(),
                    amplitude: l.amplitude.into(),
                    omega: l.omega.into(),
                    phase: l.phase.into(),
                    elbow: match l.elbow {
                        RawElbow::Up => ElbowBranch::Up,
                        RawElbow::Down => ElbowBranch::Down,
                    },
                };
                if let Some(message) = leader_reach_error(arm, &trajectory, raw.duration, id, raw.leader.len()) {
                    return Err(self.err(self.line_of(&l.id), message));
                }
                Ok(Leader {
                    id: id.clone(),
                    trajectory,
                })
            })
            .collect()
    }

    /// Two markers in the same place at t = 0: physically impossible, and
    /// what one camera measures would be ambiguous.
    fn check_starts_apart(
        &self,
        ids: &Ids<'_>,
        arm: &ArmGeometry,
        followers: &[Follower],
        leaders: &[Leader],
        radius: f64,
    ) -> Result<()> {
        let starts: Vec<Vector2<f64>> = followers
            .iter()
            .map(|f| tip(arm, &f.base, &f.q0))
            .chain(leaders.iter().map(|l| l.trajectory.tip(0.0)))
            .collect();
        let diameter = 2.0 * radius;
        for a in 0..starts.len() {
            for b in a + 1..starts.len() {
                let gap = (starts[a] - starts[b]).norm();
                if gap < diameter {
                    let (id_a, id_b) = (ids[a].0, ids[b].0);
                    return Err(self.err(
                        self.line_of(id_b),
                        format!(
                            "{} and {} start with their markers {gap:.4} m apart, less than a marker's diameter \
                             ({diameter} m): the spheres would overlap",
                            id_a.get_ref(),
                            id_b.get_ref()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `[[edge]]`: indices follow the paper, followers first (Lemma 1).
    fn graph(&self, raw: &RawScenario, ids: &Ids<'_>) -> Result<Graph> {
        let index_of = |name: &str| ids.iter().position(|(id, _)| id.get_ref() == name);
        let edge_label = |k: usize| {
            let e = &raw.edge[k];
            format!("edge {} ({} → {})", k + 1, e.from.get_ref(), e.to.get_ref())
        };
        let mut edges = Vec::with_capacity(raw.edge.len());
        for (k, e) in raw.edge.iter().enumerate() {
            let endpoint = |id: &Spanned<String>| {
                index_of(id.get_ref()).ok_or_else(|| {
                    self.err(
                        self.line_of(id),
                        format!("{}: unknown id `{}`", edge_label(k), id.get_ref()),
                    )
                })
            };
            let from = endpoint(&e.from)?;
            let to = endpoint(&e.to)?;
            edges.push(Edge {
                from,
                to,
                weight: e.weight,
            });
        }
        Graph::new(raw.follower.len(), raw.leader.len(), &edges).map_err(|g| {
            let edge_line = |k: usize| self.line_of(&raw.edge[k].from);
            match g {
                GraphError::OutOfRange { edge } => self.err(edge_line(edge), format!("{}: unknown id", edge_label(edge))),
                GraphError::SelfEdge { edge, .. } => {
                    self.err(edge_line(edge), format!("{}: a robot cannot observe itself", edge_label(edge)))
                }
                GraphError::LeaderObserves { edge, .. } => self.err(
                    edge_line(edge),
                    format!(
                        "{}: `to` is a leader; leaders observe no one, so an edge may only end at a follower",
                        edge_label(edge)
                    ),
                ),
                GraphError::BadWeight { edge, weight } => self.err(
                    edge_line(edge),
                    format!("{}: weight must be finite and > 0, got {weight}", edge_label(edge)),
                ),
                GraphError::Duplicate { edge, first } => self.err(
                    edge_line(edge),
                    format!("{}: repeats {}", edge_label(edge), edge_label(first)),
                ),
                GraphError::NoLeaderPath { follower } => self.err(
                    self.line_of(&raw.follower[follower].id),
                    format!(
                        "follower {} has no directed path from any leader, so its containment target is undefined (Lemma 1)",
                        raw.follower[follower].id.get_ref()
                    ),
                ),
            }
        })
    }
}

/// `duration` and `dt`: positive, a whole number of steps, not too many.
fn check_time(duration: f64, dt: f64) -> Result<(), String> {
    positive("duration", duration)?;
    positive("dt", dt)?;
    if dt > duration {
        return Err(format!("`dt` ({dt}) exceeds `duration` ({duration})"));
    }
    let steps = duration / dt;
    if (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) {
        return Err(format!(
            "`duration` ({duration} s) must be a whole number of `dt` steps ({dt} s)"
        ));
    }
    if duration / dt > MAX_CONTROL_STEPS {
        return Err(format!(
            "`duration`/`dt` = {:.3e} control steps; at most {MAX_CONTROL_STEPS:.0e} are allowed",
            duration / dt
        ));
    }
    Ok(())
}

/// The mast stands on link 2, and a camera cannot outrun the control loop.
fn check_camera_on_arm(camera: &Camera, arm: &ArmGeometry, dt: f64) -> Result<(), String> {
    if camera.mount.behind_tip >= arm.l2 {
        return Err(format!(
            "`camera.mount_behind_tip` ({} m) must be shorter than link 2 (`arm.l2` = {} m): the mast stands on link 2",
            camera.mount.behind_tip, arm.l2
        ));
    }
    if camera.rate_hz * dt > 1.0 + 1e-9 {
        return Err(format!(
            "`camera.rate_hz` ({} Hz) exceeds the control rate 1/dt ({} Hz)",
            camera.rate_hz,
            1.0 / dt
        ));
    }
    Ok(())
}

/// Total samples the reach checks of one scenario may take, shared by its
/// leaders, so that validation stays well under a second however many
/// leaders a file declares.
const REACH_SAMPLE_BUDGET: usize = 4_000_000;

/// The message for a leader whose tip leaves its arm's reach during the
/// run, if it does ([`LeaderTrajectory::leaves_reach`], with this leader's
/// share of [`REACH_SAMPLE_BUDGET`] among the scenario's `leaders`).
fn leader_reach_error(
    arm: &ArmGeometry,
    trajectory: &LeaderTrajectory,
    duration: f64,
    id: &str,
    leaders: usize,
) -> Option<String> {
    let (t, p) = trajectory.leaves_reach(arm, duration, REACH_SAMPLE_BUDGET / leaders.max(1))?;
    let d = (p - trajectory.base).norm();
    let (min, max) = ((arm.l1 - arm.l2).abs(), arm.l1 + arm.l2);
    Some(format!(
        "leader {id}: tip ({:.4}, {:.4}) at t = {t:.3} s is {d:.4} m from its base, outside the arm's reach \
         [{min:.4}, {max:.4}] m",
        p[0], p[1]
    ))
}
