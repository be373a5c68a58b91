//! Scenario files: raw TOML (serde, unknown keys refused) → a validated
//! [`Scenario`] that the simulation can run without further checks.
//!
//! The embedded `paper` scenario (`scenarios/paper.toml`) is the default
//! and the schema's reference: every key's default is its value there.

mod raw;

use std::path::Path;

use nalgebra::Vector2;
use toml::Spanned;

use crate::error::{Error, Result};
use crate::model::control::{ControllerParams, RbfInput};
use crate::model::dynamics::PlantParams;
use crate::model::graph::{Edge, Graph, GraphError};
use crate::model::kinematics::{ArmGeometry, ElbowBranch, StereoMount, tip};
use crate::model::leaders::LeaderTrajectory;
use crate::model::rbf::RbfParams;
use crate::model::stereo::{Damping, StereoParams};
use crate::render::RenderOptions;
use crate::vision::camera::Intrinsics;
use crate::vision::noise::NoiseParams;

/// The built-in scenarios, by name.
pub const BUILTIN_NAMES: &[&str] = &["paper", "large"];

/// Source text of the built-in scenario `name`.
pub fn builtin_source(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(include_str!("../../scenarios/paper.toml")),
        "large" => Some(include_str!("../../scenarios/large.toml")),
        _ => None,
    }
}

pub use raw::BetweenFrames;
use raw::{RawElbow, RawRbfInput, RawScenario};

/// The marker every robot carries on a post at its tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerParams {
    /// Sphere radius r, m. Default 0.008.
    pub radius: f64,
    /// Height h of the sphere centre above the arm plane, m (h < z_L).
    /// Default 0.03.
    pub height: f64,
}

impl Default for MarkerParams {
    fn default() -> Self {
        Self {
            radius: 0.008,
            height: 0.03,
        }
    }
}

/// A dynamic leader.
#[derive(Debug, Clone, PartialEq)]
pub struct Leader {
    pub id: String,
    pub trajectory: LeaderTrajectory,
}

/// A follower: base derived as tip0 − FK(q0) (DESIGN.md §3).
#[derive(Debug, Clone, PartialEq)]
pub struct Follower {
    pub id: String,
    pub base: Vector2<f64>,
    pub q0: Vector2<f64>,
}

/// A scenario that has passed every check.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    /// Simulated time, s.
    pub duration: f64,
    /// Control period and RK4 step, s.
    pub dt: f64,
    pub seed: u64,
    pub arm: ArmGeometry,
    pub intrinsics: Intrinsics,
    pub mount: StereoMount,
    /// Camera frames per second.
    pub camera_rate_hz: f64,
    pub marker: MarkerParams,
    pub plant: PlantParams,
    pub controller: ControllerParams,
    pub between_frames: BetweenFrames,
    /// How long a lost neighbour's last measurement is kept, s.
    pub lost_hold_s: f64,
    /// Window of the least-squares velocity estimate of a neighbour from
    /// its measured positions (rendered measurement), s.
    pub velocity_window_s: f64,
    pub noise: NoiseParams,
    pub render: RenderOptions,
    /// Test hook: make follower 1's torque NaN from this time on (to check
    /// that a failing run still finishes its outputs). Never set by files.
    pub inject_nan_at: Option<f64>,
    /// Test hook, never read from a file: the GPU device is destroyed at
    /// the first camera frame at or after this simulated time, as a driver
    /// reset or a lost eGPU would (rendered measurement).
    pub inject_gpu_loss_at: Option<f64>,
    /// Followers are robots 0..m, leaders m..n (the paper's numbering).
    pub followers: Vec<Follower>,
    pub leaders: Vec<Leader>,
    pub graph: Graph,
}

/// Upper bounds that keep a typo from asking for days of work or memory.
const MAX_CONTROL_STEPS: f64 = 1e9;
const MAX_IMAGE_SIDE: u32 = 32768;
/// Scenario files larger than this are refused before they are read.
const MAX_FILE_BYTES: u64 = 16 << 20;
/// The containment weights −L1⁻¹L2 are a dense solve, O(n³): 1000
/// followers validate in 0.2 s, while `check` of 4000 ran for minutes.
const MAX_ROBOTS: usize = 1024;
const MAX_RBF_NODES: usize = 4096;

impl Scenario {
    /// The embedded `paper` scenario.
    pub fn paper() -> Self {
        Self::from_builtin("paper").expect("the embedded paper scenario is valid")
    }

    pub fn from_builtin(name: &str) -> Result<Self> {
        let src = builtin_source(name).ok_or_else(|| Error::UnknownScenario(name.into()))?;
        Self::from_toml(src, &format!("<built-in {name}>"))
    }

    /// Loads `spec`: a path to a TOML file, or the name of a built-in.
    pub fn load(spec: &str) -> Result<Self> {
        let path = Path::new(spec);
        if path.is_file() {
            let file = path.display().to_string();
            let size = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
            if size > MAX_FILE_BYTES {
                return Err(Error::ScenarioInvalid {
                    file,
                    line: None,
                    message: format!(
                        "{size} bytes; a scenario file is at most {MAX_FILE_BYTES} (1024 robots take about 100 kB)"
                    ),
                });
            }
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            Self::from_bytes(&bytes, &file)
        } else if builtin_source(spec).is_some() {
            Self::from_builtin(spec)
        } else {
            Err(Error::UnknownScenario(spec.into()))
        }
    }

    /// Parses and validates the bytes of a scenario file, which must be
    /// UTF-8 (TOML is); `file` names it in errors.
    pub fn from_bytes(bytes: &[u8], file: &str) -> Result<Self> {
        let src = std::str::from_utf8(bytes).map_err(|e| {
            let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
            Error::ScenarioSyntax {
                file: file.into(),
                message: format!(
                    "line {line}: not UTF-8 text (invalid byte at offset {})",
                    e.valid_up_to()
                ),
            }
        })?;
        Self::from_toml(src, file)
    }

    /// Parses and validates TOML source; `file` names it in errors.
    pub fn from_toml(src: &str, file: &str) -> Result<Self> {
        let raw: RawScenario = toml::from_str(src).map_err(|e| Error::ScenarioSyntax {
            file: file.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Validator { src, file }.validate(raw)
    }

    /// Replaces the duration (`--duration`), with the checks that depend on it.
    pub fn set_duration(&mut self, duration: f64) -> Result<()> {
        let invalid = |message: String| Error::ScenarioInvalid {
            file: "--duration".into(),
            line: None,
            message,
        };
        if !(duration.is_finite() && duration >= self.dt) {
            return Err(invalid(format!(
                "must be a finite number ≥ dt ({} s), got {duration}",
                self.dt
            )));
        }
        if duration / self.dt > MAX_CONTROL_STEPS {
            return Err(invalid(format!(
                "{duration} s is more than {MAX_CONTROL_STEPS:.0e} control steps"
            )));
        }
        for l in &self.leaders {
            if let Some(message) = leader_reach_error(&self.arm, &l.trajectory, duration, &l.id, self.leaders.len()) {
                return Err(invalid(message));
            }
        }
        self.duration = duration;
        Ok(())
    }

    /// The true focal length and baseline of the rig.
    pub fn stereo(&self) -> StereoParams {
        StereoParams {
            focal_px: self.intrinsics.focal_px,
            baseline: self.mount.baseline,
        }
    }

    pub fn robot_count(&self) -> usize {
        self.followers.len() + self.leaders.len()
    }

    /// Id of robot `index` (followers first, then leaders).
    pub fn robot_id(&self, index: usize) -> &str {
        let m = self.followers.len();
        if index < m {
            &self.followers[index].id
        } else {
            &self.leaders[index - m].id
        }
    }

    /// Control steps in the run.
    pub fn control_steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }

    /// The focal length and baseline the controllers believe:
    /// the true ones times `[noise] focal_scale` and `baseline_scale`
    /// (calibration error).
    pub fn controller_stereo(&self) -> StereoParams {
        StereoParams {
            focal_px: self.intrinsics.focal_px * self.noise.focal_scale,
            baseline: self.mount.baseline * self.noise.baseline_scale,
        }
    }

    /// Desired features m_d = (f (h − z_L)/Z_d, 0, f B/Z_d) of the
    /// follower's own marker in its own left camera (DESIGN.md §2), with
    /// the given focal length and baseline (the controller's own).
    pub fn desired_features(&self, stereo: &StereoParams) -> nalgebra::Vector3<f64> {
        let f = stereo.focal_px;
        let zd = self.mount.behind_tip;
        nalgebra::Vector3::new(
            f * (self.marker.height - self.mount.height) / zd,
            0.0,
            f * stereo.baseline / zd,
        )
    }
}

struct Validator<'a> {
    src: &'a str,
    file: &'a str,
}

impl Validator<'_> {
    fn err(&self, line: Option<usize>, message: impl Into<String>) -> Error {
        Error::ScenarioInvalid {
            file: self.file.into(),
            line,
            message: message.into(),
        }
    }

    fn line_of<T>(&self, s: &Spanned<T>) -> Option<usize> {
        let offset = s.span().start.min(self.src.len());
        Some(self.src[..offset].matches('\n').count() + 1)
    }

    fn finite(&self, key: &str, values: &[f64]) -> Result<()> {
        match values.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(self.err(None, format!("`{key}` must be a finite number, got {v}"))),
            None => Ok(()),
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<()> {
        self.finite(key, &[v])?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.err(None, format!("`{key}` must be > 0, got {v}")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<()> {
        self.finite(key, &[v])?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.err(None, format!("`{key}` must be ≥ 0, got {v}")))
        }
    }

    fn validate(&self, raw: RawScenario) -> Result<Scenario> {
        // Time.
        self.positive("duration", raw.duration)?;
        self.positive("dt", raw.dt)?;
        if raw.dt > raw.duration {
            return Err(self.err(None, format!("`dt` ({}) exceeds `duration` ({})", raw.dt, raw.duration)));
        }
        let steps = raw.duration / raw.dt;
        if (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) {
            return Err(self.err(
                None,
                format!(
                    "`duration` ({} s) must be a whole number of `dt` steps ({} s)",
                    raw.duration, raw.dt
                ),
            ));
        }
        if raw.duration / raw.dt > MAX_CONTROL_STEPS {
            return Err(self.err(
                None,
                format!(
                    "`duration`/`dt` = {:.3e} control steps; at most {MAX_CONTROL_STEPS:.0e} are allowed",
                    raw.duration / raw.dt
                ),
            ));
        }

        // Arm.
        self.positive("arm.l1", raw.arm.l1)?;
        self.positive("arm.l2", raw.arm.l2)?;
        let arm = ArmGeometry {
            l1: raw.arm.l1,
            l2: raw.arm.l2,
        };

        // Camera and marker.
        let c = &raw.camera;
        for (key, side) in [("camera.width", c.width), ("camera.height", c.height)] {
            if side == 0 || side > MAX_IMAGE_SIDE {
                return Err(self.err(None, format!("`{key}` must be in 1..={MAX_IMAGE_SIDE} px, got {side}")));
            }
        }
        self.positive("camera.focal_px", c.focal_px)?;
        self.positive("camera.near", c.near)?;
        self.positive("camera.baseline", c.baseline)?;
        self.positive("camera.mount_behind_tip", c.mount_behind_tip)?;
        self.finite("camera.mount_height", &[c.mount_height])?;
        self.positive("camera.rate_hz", c.rate_hz)?;
        if c.mount_behind_tip >= arm.l2 {
            return Err(self.err(
                None,
                format!(
                    "`camera.mount_behind_tip` ({} m) must be shorter than link 2 (`arm.l2` = {} m): the mast stands on link 2",
                    c.mount_behind_tip, arm.l2
                ),
            ));
        }
        if c.rate_hz * raw.dt > 1.0 + 1e-9 {
            return Err(self.err(
                None,
                format!(
                    "`camera.rate_hz` ({} Hz) exceeds the control rate 1/dt ({} Hz)",
                    c.rate_hz,
                    1.0 / raw.dt
                ),
            ));
        }
        let mut intrinsics = Intrinsics::centred(c.width, c.height, c.focal_px);
        intrinsics.near = c.near;
        if let Some(cx) = c.cx {
            self.finite("camera.cx", &[cx])?;
            intrinsics.cx = cx;
        }
        if let Some(cy) = c.cy {
            self.finite("camera.cy", &[cy])?;
            intrinsics.cy = cy;
        }
        let mount = StereoMount {
            behind_tip: c.mount_behind_tip,
            height: c.mount_height,
            baseline: c.baseline,
        };
        self.positive("marker.radius", raw.marker.radius)?;
        self.finite("marker.height", &[raw.marker.height])?;
        if raw.marker.height >= mount.height {
            return Err(self.err(
                None,
                format!(
                    "`marker.height` ({} m) must be below `camera.mount_height` ({} m): the cameras look down on the markers",
                    raw.marker.height, mount.height
                ),
            ));
        }
        let marker = MarkerParams {
            radius: raw.marker.radius,
            height: raw.marker.height,
        };

        // Plant.
        let p = &raw.plant;
        self.positive("plant.inertia_scale", p.inertia_scale)?;
        self.non_negative("plant.viscous", p.viscous)?;
        self.non_negative("plant.coulomb", p.coulomb)?;
        self.positive("plant.coulomb_smoothing", p.coulomb_smoothing)?;
        self.finite("plant.disturbance_amplitude", &p.disturbance_amplitude)?;
        self.finite("plant.disturbance_omega", &p.disturbance_omega)?;
        let plant = PlantParams {
            inertia_scale: p.inertia_scale,
            viscous: p.viscous,
            coulomb: p.coulomb,
            coulomb_smoothing: p.coulomb_smoothing,
            disturbance_amplitude: p.disturbance_amplitude.into(),
            disturbance_omega: p.disturbance_omega.into(),
        };

        // Controller.
        let k = &raw.controller;
        self.positive("controller.lambda", k.lambda)?;
        self.positive("controller.kv", k.kv)?;
        self.positive("controller.gamma", k.gamma)?;
        self.non_negative("controller.eta", k.eta)?;
        self.positive("controller.rbf_width", k.rbf_width)?;
        self.finite("controller.rbf_centre_span", &k.rbf_centre_span)?;
        self.positive("controller.rbf_weight_bound", k.rbf_weight_bound)?;
        self.non_negative("controller.rbf_sigma", k.rbf_sigma)?;
        self.non_negative("controller.damping_threshold", k.damping_threshold)?;
        self.non_negative("controller.damping_max", k.damping_max)?;
        self.non_negative("controller.accel_filter_s", k.accel_filter_s)?;
        self.non_negative("controller.lost_hold_s", k.lost_hold_s)?;
        self.positive("controller.velocity_window_s", k.velocity_window_s)?;
        if k.rbf_nodes == 0 || k.rbf_nodes > MAX_RBF_NODES {
            return Err(self.err(
                None,
                format!(
                    "`controller.rbf_nodes` must be in 1..={MAX_RBF_NODES}, got {}",
                    k.rbf_nodes
                ),
            ));
        }
        if k.rbf_inputs.is_empty() {
            return Err(self.err(None, "`controller.rbf_inputs` must name at least one input"));
        }
        let controller = ControllerParams {
            lambda: k.lambda,
            kv: k.kv,
            gamma: k.gamma,
            rbf: RbfParams {
                nodes: k.rbf_nodes,
                width: k.rbf_width,
                centre_span: k.rbf_centre_span,
                eta: k.eta,
                weight_bound: k.rbf_weight_bound,
                sigma: k.rbf_sigma,
            },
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
            accel_filter_s: k.accel_filter_s,
        };

        // Noise.
        let n = &raw.noise;
        self.non_negative("noise.pixel_sigma", n.pixel_sigma)?;
        self.non_negative("noise.centroid_sigma_px", n.centroid_sigma_px)?;
        self.finite("noise.drop_prob", &[n.drop_prob])?;
        if !(0.0..=1.0).contains(&n.drop_prob) {
            return Err(self.err(
                None,
                format!("`noise.drop_prob` must be in [0, 1], got {}", n.drop_prob),
            ));
        }
        if n.latency_frames > 1000 {
            return Err(self.err(
                None,
                format!("`noise.latency_frames` must be at most 1000, got {}", n.latency_frames),
            ));
        }
        self.non_negative("noise.full_well", n.full_well)?;
        self.non_negative("noise.exposure_s", n.exposure_s)?;
        self.positive("noise.focal_scale", n.focal_scale)?;
        self.positive("noise.baseline_scale", n.baseline_scale)?;
        if n.blur_subframes == 0 || n.blur_subframes > 64 {
            return Err(self.err(
                None,
                format!("`noise.blur_subframes` must be in 1..=64, got {}", n.blur_subframes),
            ));
        }
        if n.exposure_s > 1.0 / c.rate_hz {
            return Err(self.err(
                None,
                format!(
                    "`noise.exposure_s` ({} s) exceeds the camera period 1/rate_hz ({} s)",
                    n.exposure_s,
                    1.0 / c.rate_hz
                ),
            ));
        }
        let noise = NoiseParams {
            pixel_sigma: n.pixel_sigma,
            full_well: n.full_well,
            centroid_sigma_px: n.centroid_sigma_px,
            drop_prob: n.drop_prob,
            latency_frames: n.latency_frames,
            exposure_s: n.exposure_s,
            blur_subframes: n.blur_subframes,
            focal_scale: n.focal_scale,
            baseline_scale: n.baseline_scale,
        };

        // Rendering.
        let r = &raw.render;
        for (key, n) in [("render.msaa", r.msaa), ("render.measure_msaa", r.measure_msaa)] {
            if !matches!(n, 1 | 4 | 8) {
                return Err(self.err(None, format!("`{key}` must be 1, 4 or 8, got {n}")));
            }
        }
        for (key, side) in [
            ("render.overview_width", r.overview_width),
            ("render.overview_height", r.overview_height),
        ] {
            if side == 0 || side > MAX_IMAGE_SIDE {
                return Err(self.err(None, format!("`{key}` must be in 1..={MAX_IMAGE_SIDE} px, got {side}")));
            }
        }
        let render = RenderOptions {
            msaa: r.msaa,
            measure_msaa: r.measure_msaa,
            overview_width: r.overview_width,
            overview_height: r.overview_height,
            extract: r.extract,
            pipelined: r.pipelined,
        };

        // Robots.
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
        let mut ids: Vec<(&Spanned<String>, &str)> = Vec::new();
        for f in &raw.follower {
            ids.push((&f.id, "follower"));
        }
        for l in &raw.leader {
            ids.push((&l.id, "leader"));
        }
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

        let mut followers = Vec::with_capacity(raw.follower.len());
        for f in &raw.follower {
            let id = f.id.get_ref();
            self.finite(&format!("follower {id}: tip0"), &f.tip0)?;
            self.finite(&format!("follower {id}: q0_deg"), &f.q0_deg)?;
            let q0 = Vector2::new(f.q0_deg[0].to_radians(), f.q0_deg[1].to_radians());
            let tip0 = Vector2::from(f.tip0);
            let base = tip0 - tip(&arm, &Vector2::zeros(), &q0);
            followers.push(Follower {
                id: id.clone(),
                base,
                q0,
            });
        }

        let mut leaders = Vec::with_capacity(raw.leader.len());
        for l in &raw.leader {
            let id = l.id.get_ref();
            for (key, v) in [
                ("base", &l.base),
                ("tip0", &l.tip0),
                ("amplitude", &l.amplitude),
                ("omega", &l.omega),
                ("phase", &l.phase),
            ] {
                self.finite(&format!("leader {id}: {key}"), v)?;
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
            if let Some(message) = leader_reach_error(&arm, &trajectory, raw.duration, id, raw.leader.len()) {
                return Err(self.err(self.line_of(&l.id), message));
            }
            leaders.push(Leader {
                id: id.clone(),
                trajectory,
            });
        }

        // Two markers in the same place at t = 0: physically impossible, and
        // what one camera measures would be ambiguous.
        let starts: Vec<Vector2<f64>> = followers
            .iter()
            .map(|f: &Follower| tip(&arm, &f.base, &f.q0))
            .chain(leaders.iter().map(|l: &Leader| l.trajectory.tip(0.0)))
            .collect();
        let diameter = 2.0 * raw.marker.radius;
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

        // Graph: indices follow the paper, followers first.
        let index_of = |name: &str| ids.iter().position(|(id, _)| id.get_ref() == name);
        let mut edges = Vec::with_capacity(raw.edge.len());
        for (k, e) in raw.edge.iter().enumerate() {
            let label = format!("edge {} ({} → {})", k + 1, e.from.get_ref(), e.to.get_ref());
            let from = index_of(e.from.get_ref()).ok_or_else(|| {
                self.err(
                    self.line_of(&e.from),
                    format!("{label}: unknown id `{}`", e.from.get_ref()),
                )
            })?;
            let to = index_of(e.to.get_ref())
                .ok_or_else(|| self.err(self.line_of(&e.to), format!("{label}: unknown id `{}`", e.to.get_ref())))?;
            edges.push(Edge {
                from,
                to,
                weight: e.weight,
            });
        }
        let graph = Graph::new(followers.len(), leaders.len(), &edges).map_err(|g| {
            let edge_label = |k: usize| {
                let e = &raw.edge[k];
                format!("edge {} ({} → {})", k + 1, e.from.get_ref(), e.to.get_ref())
            };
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
        })?;

        Ok(Scenario {
            name: raw.name,
            duration: raw.duration,
            dt: raw.dt,
            seed: raw.seed,
            arm,
            intrinsics,
            mount,
            camera_rate_hz: c.rate_hz,
            marker,
            plant,
            controller,
            between_frames: k.between_frames,
            lost_hold_s: k.lost_hold_s,
            velocity_window_s: k.velocity_window_s,
            noise,
            render,
            inject_nan_at: None,
            inject_gpu_loss_at: None,
            followers,
            leaders,
            graph,
        })
    }
}

/// Total samples the reach checks of one scenario may take, shared by its
/// leaders, so that validation stays well under a second however many
/// leaders a file declares.
const REACH_SAMPLE_BUDGET: usize = 4_000_000;

/// Checks that a leader's tip stays inside the arm's reachable annulus
/// [|l1 − l2|, l1 + l2] over [0, duration]. The distance d(t) from the base
/// changes no faster than L = ‖A ∘ ω‖, so from a sample with margin μ to
/// the annulus' edges the tip cannot leave it for μ/L: the check steps by
/// that, which is exact wherever μ > L·h_min, and resolves trajectories
/// that graze an edge at h_min = 1/64 of the fastest axis' period (or
/// coarser, to keep this leader's share of [`REACH_SAMPLE_BUDGET`] among
/// the scenario's `leaders`).
fn leader_reach_error(
    arm: &ArmGeometry,
    trajectory: &LeaderTrajectory,
    duration: f64,
    id: &str,
    leaders: usize,
) -> Option<String> {
    let budget = REACH_SAMPLE_BUDGET / leaders.max(1);
    let (min, max) = ((arm.l1 - arm.l2).abs(), arm.l1 + arm.l2);
    let speed = trajectory.amplitude.component_mul(&trajectory.omega).norm();
    let omega_max = trajectory.omega.abs().max();
    let h_min = if omega_max > 0.0 {
        (std::f64::consts::TAU / omega_max / 64.0).max(duration / budget.max(1) as f64)
    } else {
        duration
    };
    let mut t = 0.0;
    loop {
        let p = trajectory.tip(t);
        let d = (p - trajectory.base).norm();
        let margin = (d - min).min(max - d);
        if margin.is_nan() || margin < 0.0 {
            return Some(format!(
                "leader {id}: tip ({:.4}, {:.4}) at t = {t:.3} s is {d:.4} m from its base, outside the arm's reach \
                 [{min:.4}, {max:.4}] m",
                p[0], p[1]
            ));
        }
        if t >= duration {
            return None;
        }
        let step = if speed > 0.0 {
            (margin / speed).max(h_min)
        } else {
            duration
        };
        t = (t + step).min(duration);
    }
}
