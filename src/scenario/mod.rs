//! Scenario files: raw TOML (serde, unknown keys refused) → a validated
//! [`Scenario`] that the simulation can run without further checks.
//!
//! A `Scenario` is valid by construction: its fields are private, and the
//! only ways to one are [`Scenario::from_toml`] (and the loaders built on
//! it) and [`Scenario::with_overrides`], which edits the TOML source and
//! validates the result as it would a file.
//!
//! The embedded `paper` scenario (`scenarios/paper.toml`) is the default
//! and the schema's reference: every key's default is its value there.

mod belief;
pub mod keys;
mod options;
mod overrides;
mod raw;
mod validate;

use std::path::Path;

use nalgebra::{Vector2, Vector3};

use crate::error::{Error, Result};
use crate::estimate::{EstimatorKind, EstimatorParams};
use crate::model::control::{ControllerParams, Law};
use crate::model::dynamics::PlantParams;
use crate::model::graph::Graph;
use crate::model::kinematics::{ArmGeometry, StereoMount};
use crate::model::leaders::LeaderTrajectory;
use crate::model::stereo::StereoParams;
use crate::vision::camera::{Intrinsics, RigCalibration, sphere_image};
use crate::vision::lens::Distortion;
use crate::vision::noise::CentroidJitter;
use crate::vision::rolling::RollingShutter;

pub use belief::Belief;
pub use options::{
    BetweenFrames, CentroidSigmaModel, Desired, Extraction, Feedback, MetricsWindow, NoiseParams, RenderOptions,
    VelocitySource,
};
pub use overrides::{Override, plain_value};

/// The built-in scenarios, by name.
pub const BUILTIN_NAMES: &[&str] = &["paper", "large", "wide_lens"];

/// Source text of the built-in scenario `name`.
pub fn builtin_source(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(include_str!("../../scenarios/paper.toml")),
        "large" => Some(include_str!("../../scenarios/large.toml")),
        "wide_lens" => Some(include_str!("../../scenarios/wide_lens.toml")),
        _ => None,
    }
}

/// Scenario files larger than this are refused before they are read.
const MAX_FILE_BYTES: u64 = 16 << 20;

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

/// A follower: base derived as tip0 − FK(q0) (docs/design.md §3).
#[derive(Debug, Clone, PartialEq)]
pub struct Follower {
    pub id: String,
    pub base: Vector2<f64>,
    pub q0: Vector2<f64>,
    /// The control law it runs (`[[follower]] law`, else `[controller] law`).
    pub law: Law,
    /// How it estimates its neighbours (`[[follower]] estimator`, else
    /// `[controller] estimator`).
    pub estimator: EstimatorKind,
}

/// A scenario that has passed every check.
#[derive(Debug, Clone)]
pub struct Scenario {
    name: String,
    duration: f64,
    dt: f64,
    seed: u64,
    arm: ArmGeometry,
    intrinsics: Intrinsics,
    /// True lenses of the left and right cameras.
    lens: [Distortion; 2],
    /// What the followers believe of their cameras and arms.
    belief: Belief,
    mount: StereoMount,
    camera_rate_hz: f64,
    /// `[camera] line_time_s` > 0: when each row is read.
    rolling_shutter: Option<RollingShutter>,
    marker: MarkerParams,
    plant: PlantParams,
    controller: ControllerParams,
    between_frames: BetweenFrames,
    desired: Desired,
    feedback: Feedback,
    velocity: VelocitySource,
    lost_hold_s: f64,
    estimator: EstimatorParams,
    /// Whether the file names an estimator (`[controller] estimator` or a
    /// follower's): the runs then log the estimates and their truth.
    estimator_named: bool,
    noise: NoiseParams,
    render: RenderOptions,
    metrics_window: MetricsWindow,
    /// Followers are robots 0..m, leaders m..n (the paper's numbering).
    followers: Vec<Follower>,
    leaders: Vec<Leader>,
    graph: Graph,
    source: Source,
}

/// The TOML a scenario was validated from, and what names it in messages
/// (the file, and any overrides applied). Its `Debug` gives the size only,
/// so that a scenario's `Debug` shows the values it holds, whatever text
/// they came from.
#[derive(Clone)]
struct Source {
    text: String,
    label: String,
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Source({} bytes)", self.text.len())
    }
}

impl Scenario {
    /// The embedded `paper` scenario.
    pub fn paper() -> Self {
        Self::from_builtin("paper").expect("the embedded paper scenario is valid")
    }

    pub fn from_builtin(name: &str) -> Result<Self> {
        let src = builtin_source(name).ok_or_else(|| unknown(name))?;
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
            Err(unknown(spec))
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
        let syntax = |message: String| Error::ScenarioSyntax {
            file: file.into(),
            message: message.trim_end().to_string(),
        };
        let raw: raw::RawScenario = toml::from_str(src).map_err(|e| syntax(e.to_string()))?;
        // TOML's own rules, which the deserializer above lets pass where
        // the target is a float (an integer beyond 64 bits): the document
        // must also be one that can be edited by key (`--set`).
        overrides::check_document(src).map_err(syntax)?;
        validate::Validator { src, file }.validate(raw)
    }

    /// This scenario with `overrides` applied to its source, in order, and
    /// validated again as a whole: a bad key or value is refused exactly as
    /// in a file, with the override that caused it named.
    pub fn with_overrides(&self, overrides: &[Override]) -> Result<Self> {
        if overrides.is_empty() {
            return Ok(self.clone());
        }
        let source = overrides::apply(&self.source.text, overrides)?;
        let origins: Vec<&str> = overrides.iter().map(|o| o.origin.as_str()).collect();
        let file = format!("{} with {}", self.source.label, origins.join(", "));
        Self::from_toml(&source, &file)
    }

    /// This scenario with one dotted key set to a TOML value:
    /// `with_set("noise.latency_frames", "2")`.
    pub fn with_set(&self, key: &str, value: &str) -> Result<Self> {
        self.with_overrides(&[Override::parse_set(&format!("{key}={value}"))?])
    }

    /// The TOML source this scenario was validated from (overrides applied).
    pub fn to_toml(&self) -> &str {
        &self.source.text
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// What errors call the source this scenario was validated from (a
    /// path, or `<built-in paper>`).
    pub fn source_label(&self) -> &str {
        &self.source.label
    }

    /// Simulated time, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Control period and RK4 step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn arm(&self) -> &ArmGeometry {
        &self.arm
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The true lenses, left and right camera (`[camera] distortion`,
    /// `distortion_right`).
    pub fn lens(&self) -> &[Distortion; 2] {
        &self.lens
    }

    /// Whether a camera has a lens or the calibration is off in its lens or
    /// principal point: the measurements then map pixels through the lenses
    /// ([`crate::vision::lens`]); otherwise they take the pinhole path, bit
    /// for bit as without these keys.
    pub fn uses_lens_model(&self) -> bool {
        !self.rig_calibration().is_pinhole()
    }

    /// The rig's true and believed cameras (see
    /// [`Scenario::uses_lens_model`]).
    pub fn rig_calibration(&self) -> RigCalibration {
        RigCalibration {
            intrinsics: self.intrinsics,
            lens: self.lens,
            assumed: self.belief.intrinsics,
            assumed_lens: self.belief.lens,
        }
    }

    /// What the followers believe of their cameras and arms ([`Belief`]):
    /// what every computation of theirs takes.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    pub fn mount(&self) -> &StereoMount {
        &self.mount
    }

    /// Camera frames per second.
    pub fn camera_rate_hz(&self) -> f64 {
        self.camera_rate_hz
    }

    /// The cameras' rolling shutter (`[camera] line_time_s`); `None`: a
    /// global shutter, every row exposed at the frame's time stamp.
    pub fn rolling_shutter(&self) -> Option<&RollingShutter> {
        self.rolling_shutter.as_ref()
    }

    pub fn marker(&self) -> &MarkerParams {
        &self.marker
    }

    pub fn plant(&self) -> &PlantParams {
        &self.plant
    }

    pub fn controller(&self) -> &ControllerParams {
        &self.controller
    }

    pub fn between_frames(&self) -> BetweenFrames {
        self.between_frames
    }

    /// Where the desired features m_d come from.
    pub fn desired(&self) -> Desired {
        self.desired
    }

    /// Where the target features m in e = m_d − m come from.
    pub fn feedback(&self) -> Feedback {
        self.feedback
    }

    /// Where the target velocity V_o comes from.
    pub fn velocity(&self) -> VelocitySource {
        self.velocity
    }

    /// How long a lost neighbour's last measurement is kept, s.
    pub fn lost_hold_s(&self) -> f64 {
        self.lost_hold_s
    }

    /// Window of the `window` estimator's least-squares quadratic, s.
    pub fn velocity_window_s(&self) -> f64 {
        self.estimator.window_s
    }

    /// The built-in estimators' settings.
    pub fn estimator_params(&self) -> &EstimatorParams {
        &self.estimator
    }

    /// Whether the scenario names an estimator: its runs then log each
    /// neighbour's estimate beside its truth.
    pub fn logs_estimates(&self) -> bool {
        self.estimator_named
    }

    pub fn noise(&self) -> &NoiseParams {
        &self.noise
    }

    /// The centroid jitter the measurement adds to each view (`[noise]
    /// centroid_sigma_px`, `centroid_sigma_model`): with the `area` model
    /// σ is stated at the true image area of the marker
    /// `centroid_sigma_distance_m` away on the optical axis. Noise is the
    /// sensor's, so it is sized by the true camera.
    pub fn centroid_jitter(&self) -> CentroidJitter {
        let n = &self.noise;
        let reference_area_px = match n.centroid_sigma_model {
            CentroidSigmaModel::Constant => None,
            CentroidSigmaModel::Area => Some(
                sphere_image(
                    &self.intrinsics,
                    &nalgebra::Vector3::new(0.0, 0.0, n.centroid_sigma_distance_m),
                    self.marker.radius,
                )
                .expect("validation puts the reference distance beyond the marker radius")
                .area(),
            ),
        };
        CentroidJitter {
            sigma_px: n.centroid_sigma_px,
            reference_area_px,
        }
    }

    pub fn render(&self) -> &RenderOptions {
        &self.render
    }

    /// The window [t0, t1] (s) the steady-state statistics are taken over
    /// (`[metrics] window`; default the second half of the run), t1 at most
    /// the duration.
    pub fn metrics_window(&self) -> [f64; 2] {
        self.metrics_window.resolve(self.duration)
    }

    /// Robots 0..m, in the paper's numbering.
    pub fn followers(&self) -> &[Follower] {
        &self.followers
    }

    /// Robots m..n.
    pub fn leaders(&self) -> &[Leader] {
        &self.leaders
    }

    pub fn graph(&self) -> &Graph {
        &self.graph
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

    /// Where the follower believes its own marker is in its left camera,
    /// m: (h − ẑ_L, 0, Ẑ_d) (docs/design.md §2) with its believed mount.
    fn believed_own_marker(&self) -> Vector3<f64> {
        let mount = &self.belief.mount;
        Vector3::new(self.marker.height - mount.height, 0.0, mount.behind_tip)
    }

    /// The image areas (left, right; px²) the follower expects of its own
    /// marker from its believed rig (f̂, B̂, Z_d, z_L): what a partly
    /// hidden own marker is judged against before it has been taught.
    pub fn expected_own_area(&self) -> [f64; 2] {
        let b = &self.belief;
        let left = self.believed_own_marker();
        let right = left - Vector3::new(b.mount.baseline, 0.0, 0.0);
        [left, right].map(|x| sphere_image(&b.intrinsics, &x, self.marker.radius).map_or(0.0, |img| img.area()))
    }

    /// Desired features m_d = (f (h − z_L)/Z_d, 0, f B/Z_d) of the
    /// follower's own marker in its own left camera (docs/design.md §2),
    /// with the given focal length and baseline: the `model` set-point
    /// with the controller's own, and what a `taught` one holds until it
    /// is taught.
    pub fn desired_features(&self, stereo: &StereoParams) -> Vector3<f64> {
        let f = stereo.focal_px;
        let own = self.believed_own_marker();
        Vector3::new(f * own[0] / own[2], 0.0, f * stereo.baseline / own[2])
    }
}

fn unknown(name: &str) -> Error {
    Error::UnknownScenario {
        name: name.into(),
        builtins: BUILTIN_NAMES,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_override_gives_the_scenario_its_file_would_with_that_value() {
        let paper = Scenario::paper();
        let edited = paper.with_set("noise.latency_frames", "3").unwrap();
        assert_eq!(edited.noise().latency_frames, 3);
        let by_hand = builtin_source("paper")
            .unwrap()
            .replace("latency_frames = 0", "latency_frames = 3");
        let file = Scenario::from_toml(&by_hand, "by hand").unwrap();
        assert_eq!(edited.noise(), file.noise());
        assert_eq!(edited.to_toml(), by_hand);
    }

    #[test]
    fn a_bad_override_is_refused_naming_it_and_the_rule_it_breaks() {
        let paper = Scenario::paper();
        let err = paper.with_set("noise.latency_frames", "2000").unwrap_err();
        assert_eq!(err.exit_code(), 2);
        let text = err.to_string();
        assert!(text.contains("--set noise.latency_frames=2000"), "{text}");
        assert!(text.contains("`noise.latency_frames` must be at most 1000"), "{text}");
        let err = paper.with_set("noise.bogus", "1").unwrap_err().to_string();
        assert!(err.contains("unknown field `bogus`"), "{err}");
        let err = paper.with_set("camera.width", "\"wide\"").unwrap_err().to_string();
        assert!(
            err.contains("--set camera.width=\"wide\"") && err.contains("invalid type"),
            "{err}"
        );
    }

    #[test]
    fn the_word_true_names_the_truth_as_a_string_or_a_bare_literal() {
        let paper = Scenario::paper();
        for value in ["\"true\"", "true"] {
            let sc = paper.with_set("controller.feedback", value).unwrap();
            assert_eq!(sc.feedback(), Feedback::True);
            let sc = paper.with_set("controller.desired", value).unwrap();
            assert_eq!(sc.desired(), Desired::True);
        }
        assert_eq!(paper.feedback(), Feedback::Measured);
        let err = paper.with_set("controller.feedback", "false").unwrap_err().to_string();
        assert!(err.contains("one of `measured`, `true`"), "{err}");
        let err = paper
            .with_set("controller.desired", "\"exact\"")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown variant `exact`") && err.contains("`taught`, `model`, `true`"),
            "{err}"
        );
    }

    #[test]
    fn overrides_that_are_only_valid_together_are_checked_together() {
        let paper = Scenario::paper();
        let both = paper
            .with_overrides(&[
                Override::parse_set("dt=0.002").unwrap(),
                Override::parse_set("duration=1.002").unwrap(),
            ])
            .unwrap();
        assert_eq!((both.dt(), both.duration()), (0.002, 1.002));
        assert!(paper.with_set("duration", "1.0005").is_err());
    }
}
