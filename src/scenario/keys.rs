//! The scenario keys' reference, written once: every key the file format
//! accepts with its type, default, unit, range and what it does.
//! `stereoservo keys [--markdown]` prints it and `docs/scenario.md` is its
//! Markdown; tests hold it to the parser (every key the parser accepts is
//! here, and every key here is accepted), to the built-in scenarios and to
//! the choices' spellings.
//!
//! The defaults are not retyped: each is formatted, as a TOML literal, from
//! the same `Default` the parser starts from ([`RawScenario::default`]),
//! except where the default is not one value (a key that defaults to
//! another's value says so in words).

use serde::Serialize;

use super::raw::{RawScenario, default_amplitude, default_elbow, default_omega, default_weight};
use crate::model::control::BaselineGains;

/// One key of the reference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyDoc {
    /// Dotted, as `--set` takes it; `*` stands for an entry of `[[leader]]`,
    /// `[[follower]]` or `[[edge]]` (its id or 1-based position).
    pub key: String,
    /// The TOML type: `float`, `integer`, `bool`, `string`, `[float, float]`…
    pub ty: &'static str,
    /// The value taken when the key is absent.
    pub default: DefaultValue,
    /// The unit, or empty for a pure number or a choice.
    pub unit: &'static str,
    /// What is accepted (the values of a choice, `"a" | "b"`), or empty
    /// where any value of the type is.
    pub range: &'static str,
    /// What it does.
    pub doc: &'static str,
}

/// A key's default: a TOML literal, or words where it is not one value
/// (another key's, a derived one, none, or a required key's).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DefaultValue {
    Literal(String),
    Words(&'static str),
}

impl std::fmt::Display for DefaultValue {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Self::Literal(s) => f.write_str(s),
            Self::Words(s) => f.write_str(s),
        }
    }
}

fn words(s: &'static str) -> DefaultValue {
    DefaultValue::Words(s)
}

/// A table of the scenario file and its keys.
#[derive(Debug, Clone)]
pub struct Section {
    /// `[camera]`, `[[leader]]`, or empty for the top level.
    pub table: &'static str,
    pub keys: Vec<KeyDoc>,
}

/// A default as the TOML literal one would write.
fn literal(value: impl Serialize) -> DefaultValue {
    match toml::Value::try_from(value) {
        Ok(v) => DefaultValue::Literal(v.to_string()),
        Err(e) => unreachable!("a default is a TOML value: {e}"),
    }
}

/// Builds one section's keys (`prefix` "camera." and so on).
struct Keys {
    prefix: &'static str,
    keys: Vec<KeyDoc>,
}

impl Keys {
    fn new(prefix: &'static str) -> Self {
        Self {
            prefix,
            keys: Vec::new(),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn key(
        mut self,
        name: &str,
        ty: &'static str,
        default: DefaultValue,
        unit: &'static str,
        range: &'static str,
        doc: &'static str,
    ) -> Self {
        self.keys.push(KeyDoc {
            key: format!("{}{name}", self.prefix),
            ty,
            default,
            unit,
            range,
            doc,
        });
        self
    }

    fn section(self, table: &'static str) -> Section {
        Section { table, keys: self.keys }
    }
}

const LAWS: &str = r#""paper" | "smc_integral" | "computed_torque" | "pd_gravity" | "kinematic" | "oracle""#;
const ESTIMATORS: &str = r#""window" | "kalman" | "exact""#;

/// Every key, table by table, in the order of `scenarios/paper.toml`.
pub fn reference() -> Vec<Section> {
    let d = RawScenario::default();
    let gains = BaselineGains::default();
    let top = Keys::new("")
        .key(
            "name",
            "string",
            literal(&d.name),
            "",
            "",
            "The scenario's name, in summary.json and the logs.",
        )
        .key(
            "duration",
            "float",
            literal(d.duration),
            "s",
            "> 0, a whole number of `dt`",
            "Simulated time of a run.",
        )
        .key(
            "dt",
            "float",
            literal(d.dt),
            "s",
            "> 0",
            "The control period and the RK4 step of the plants.",
        )
        .key(
            "seed",
            "integer",
            literal(d.seed),
            "",
            "",
            "Seed of every random draw of a run (noise, drops); a sweep's `--seeds` replaces it.",
        )
        .section("");
    let arm = Keys::new("arm.")
        .key(
            "l1",
            "float",
            literal(d.arm.l1),
            "m",
            "> 0",
            "Length of link 1 of every arm.",
        )
        .key(
            "l2",
            "float",
            literal(d.arm.l2),
            "m",
            "> `camera.mount_behind_tip`",
            "Length of link 2 of every arm.",
        )
        .section("[arm]");
    let c = &d.camera;
    let camera = Keys::new("camera.")
        .key("width", "integer", literal(c.width), "px", "1..=32768", "Image width of both cameras.")
        .key("height", "integer", literal(c.height), "px", "1..=32768", "Image height of both cameras.")
        .key("focal_px", "float", literal(c.focal_px), "px", "> 0", "Focal length f of both cameras.")
        .key(
            "cx",
            "float",
            words("(width − 1)/2"),
            "px",
            "",
            "Principal point, column (OpenCV's convention: pixel centres at integers).",
        )
        .key("cy", "float", words("(height − 1)/2"), "px", "", "Principal point, row.")
        .key(
            "near",
            "float",
            literal(c.near),
            "m",
            "> 0",
            "A point closer than this along the optical axis is not seen.",
        )
        .key(
            "baseline",
            "float",
            literal(c.baseline),
            "m",
            "> 0",
            "B: the right camera's offset from the left along the camera x axis (world +z).",
        )
        .key(
            "mount_behind_tip",
            "float",
            literal(c.mount_behind_tip),
            "m",
            "> 0, < `arm.l2`",
            "Z_d: the cameras sit this far behind the tip on link 2.",
        )
        .key(
            "mount_height",
            "float",
            literal(c.mount_height),
            "m",
            "> `marker.height`",
            "z_L: the left camera's height above the arm plane (the right one at z_L + B).",
        )
        .key(
            "rate_hz",
            "float",
            literal(c.rate_hz),
            "Hz",
            "> 0, ≤ 1/`dt`",
            "Camera frames per second.",
        )
        .key(
            "distortion",
            "[float; 5]",
            literal(c.distortion),
            "",
            "finite; the distorted radius grows with the undistorted one out to the image corners",
            "The lens of both cameras: OpenCV's Brown–Conrady (`plumb_bob`) `[k1, k2, p1, p2, k3]`, in OpenCV's order and meaning, applied in normalised coordinates as `projectPoints` does.",
        )
        .key(
            "distortion_right",
            "[float; 5]",
            words("`camera.distortion`"),
            "",
            "as `distortion`",
            "The right camera's lens, where it differs.",
        )
        .section("[camera]");
    let marker = Keys::new("marker.")
        .key(
            "radius",
            "float",
            literal(d.marker.radius),
            "m",
            "> 0",
            "Radius of the marker sphere each tip carries.",
        )
        .key(
            "height",
            "float",
            literal(d.marker.height),
            "m",
            "< `camera.mount_height`",
            "Height of the sphere's centre above the arm plane (on a post at the tip).",
        )
        .section("[marker]");
    let p = &d.plant;
    let plant = Keys::new("plant.")
        .key(
            "inertia_scale",
            "float",
            literal(p.inertia_scale),
            "",
            "> 0",
            "The true M, C, G are this times the nominal ones the laws know.",
        )
        .key("viscous", "float", literal(p.viscous), "N·m·s/rad", "≥ 0", "Viscous joint friction of the true plant.")
        .key("coulomb", "float", literal(p.coulomb), "N·m", "≥ 0", "Coulomb joint friction of the true plant.")
        .key(
            "coulomb_smoothing",
            "float",
            literal(p.coulomb_smoothing),
            "rad/s",
            "> 0",
            "Coulomb friction is `coulomb · tanh(q̇ / coulomb_smoothing)`.",
        )
        .key(
            "disturbance_amplitude",
            "[float, float]",
            literal(p.disturbance_amplitude),
            "N·m",
            "",
            "a of τ_d = (a1 sin ω1 t, a2 cos ω2 t).",
        )
        .key(
            "disturbance_omega",
            "[float, float]",
            literal(p.disturbance_omega),
            "rad/s",
            "",
            "ω of τ_d.",
        )
        .key(
            "torque_limit",
            "float",
            words("none"),
            "N·m",
            "> 0",
            "The actuators saturate at ± this per joint; the plant gets, and every log shows, the limited torque (counted in `saturated_steps`, event `torque_saturated`).",
        )
        .key(
            "torque_rate_limit",
            "float",
            words("none"),
            "N·m/s",
            "> 0",
            "The actuators' slew rate per joint.",
        )
        .section("[plant]");
    let k = &d.controller;
    let controller = Keys::new("controller.")
        .key(
            "law",
            "string",
            literal(k.law),
            "",
            LAWS,
            "The control law of every follower (docs/guide.md, *Control laws*); `[[follower]] law` overrides it for one.",
        )
        .key(
            "smc_ki",
            "float",
            literal(gains.ki),
            "N·m/rad",
            "> 0; only where a follower runs `smc_integral`",
            "K_i of `smc_integral`.",
        )
        .key(
            "ct_kd",
            "float",
            literal(gains.kd),
            "1/s",
            "> 0; only where a follower runs `computed_torque`",
            "K_d of `computed_torque`.",
        )
        .key(
            "pd_kp",
            "float",
            literal(gains.kp),
            "N·m·rad/px²",
            "> 0; only where a follower runs `pd_gravity`",
            "K_p of `pd_gravity`.",
        )
        .key(
            "pd_kd",
            "float",
            literal(gains.pd_kd),
            "N·m·s/rad",
            "> 0; only where a follower runs `pd_gravity`",
            "K_d of `pd_gravity`.",
        )
        .key("lambda", "float", literal(k.lambda), "1/s", "> 0", "Λ = λ I of the sliding variable s (11).")
        .key("kv", "float", literal(k.kv), "N·m·s/rad", "> 0", "K_v of the law (16).")
        .key("gamma", "float", literal(k.gamma), "", "> 0", "γ of the L2 robust term −s/(2γ²).")
        .key("eta", "float", literal(k.eta), "", "≥ 0", "η, the adaptation gain of (17).")
        .key("rbf", "bool", literal(k.rbf), "", "", "Whether the law applies and adapts the network's Ŵᵀ Ψ.")
        .key(
            "rbf_nodes",
            "integer",
            literal(k.rbf_nodes),
            "",
            "1..=4096 nodes in all",
            "Levels a of (15): per input coordinate on a grid, nodes on the diagonal.",
        )
        .key("rbf_width", "float", literal(k.rbf_width), "", "> 0", "Width b of the Gaussians of (15).")
        .key(
            "rbf_centre_span",
            "[float, float]",
            literal(k.rbf_centre_span),
            "",
            "",
            "[c_min, c_max]: the levels c_k = c_min + k (c_max − c_min)/(a − 1).",
        )
        .key(
            "rbf_inputs",
            "list of strings",
            literal(&k.rbf_inputs),
            "",
            r#"non-empty, of "q" | "qdot" | "qdot_r" | "qddot_r""#,
            "The network's input l, concatenated: `q` (q − q(0)), `qdot`, `qdot_r`, `qddot_r`.",
        )
        .key(
            "rbf_centres",
            "string",
            literal(k.rbf_centres),
            "",
            r#""grid" | "diagonal""#,
            "The nodes' centres: every combination of the levels over the input's coordinates (`grid`, evaluated as a product of per-coordinate factors) or node k at c_k·1 (`diagonal`, the paper's).",
        )
        .key(
            "rbf_weight_bound",
            "float",
            literal(k.rbf_weight_bound),
            "",
            "> 0",
            "W_max: (17) is projected onto ‖Ŵ‖_F ≤ W_max, so a long noisy run cannot make Ŵ drift (counted in `rbf_bounded_steps`, event `weight_bound`).",
        )
        .key(
            "rbf_sigma",
            "float",
            literal(k.rbf_sigma),
            "",
            "≥ 0",
            "σ-modification Ŵ̇ = −η (Ψ sᵀ + σ Ŵ): a leak towards zero, at the cost of a bias.",
        )
        .key(
            "damping_threshold",
            "float",
            literal(k.damping_threshold),
            "px/rad",
            "≥ 0",
            "J⁺ is damped where the least singular value of J_i is below this: λ² = (1 − (s_min/threshold)²) λ_max².",
        )
        .key("damping_max", "float", literal(k.damping_max), "px/rad", "≥ 0", "λ_max of the damping.")
        .key(
            "accel_filter_s",
            "float",
            words("one camera period, 1/`camera.rate_hz`"),
            "s",
            "≥ 0",
            "Time constant of the low-pass on the backward difference that gives q̈_r (0: the raw difference, an impulse at every frame).",
        )
        .key(
            "between_frames",
            "string",
            literal(k.between_frames),
            "",
            r#""hold" | "predict""#,
            "Between camera frames, hold the target features, or predict them with ṁ = J q̇ + J_o V_o (10).",
        )
        .key(
            "desired",
            "string",
            literal(k.desired),
            "",
            r#""taught" | "model" | "true""#,
            "Where m_d comes from: `taught`, the follower's own marker as its own cameras measure it (the median of its first second, taught again when it moves); `model`, from the rig's dimensions with the controller's f̂, B̂; `true`, the exact image of the own marker through the true rig (ablations).",
        )
        .key(
            "feedback",
            "string",
            literal(k.feedback),
            "",
            r#""measured" | "true""#,
            "Where m in e = m_d − m comes from: the target point (6)–(7) of the measured neighbours, or of the same neighbours at their true positions (ablations). A bare `--set controller.feedback=true` is taken as the string.",
        )
        .key(
            "velocity",
            "string",
            literal(k.velocity),
            "",
            r#""estimated" | "exact""#,
            "The target velocity V_o of (11): estimated from the measurements, or the neighbours' true velocity (the same as `estimator = \"exact\"`).",
        )
        .key(
            "estimator",
            "string",
            words("\"window\" (with `velocity = \"exact\"`: \"exact\")"),
            "",
            ESTIMATORS,
            "How each follower estimates its neighbours (docs/guide.md, *Estimators*); `[[follower]] estimator` overrides it for one. Naming it logs the estimates against their truth.",
        )
        .key(
            "lost_hold_s",
            "float",
            literal(k.lost_hold_s),
            "s",
            "≥ 0",
            "A lost neighbour's last measurement is used this long, then dropped from the target point (the weights renormalised); `kalman` drops on its covariance instead.",
        )
        .key(
            "velocity_window_s",
            "float",
            literal(k.velocity_window_s),
            "s",
            "> 0",
            "The `window` estimator's span: each neighbour's velocity is the slope at the latest frame of a least-squares quadratic through its positions over this window.",
        )
        .section("[controller]");
    let e = &d.estimator;
    let estimator = Keys::new("estimator.")
        .key(
            "pixel_sigma_px",
            "float",
            words("`noise.centroid_sigma_px`"),
            "px",
            "≥ 0 (at least 0.05 is used)",
            "The centroid noise the `kalman` filter believes.",
        )
        .key(
            "accel_sigma",
            "float",
            literal(e.accel_sigma),
            "m/s²",
            "> 0",
            "The filter's process noise: how far its model's last derivative wanders in a second.",
        )
        .key(
            "gate_probability",
            "float",
            literal(e.gate_probability),
            "",
            "(0, 1)",
            "A measurement beyond the χ²₃ quantile of this is rejected as an outlier (unless the two before it were too).",
        )
        .key(
            "max_position_sigma_m",
            "float",
            literal(e.max_position_sigma_m),
            "m",
            "> 0",
            "An unseen neighbour is dropped from the target point once its predicted position's largest σ passes this.",
        )
        .key(
            "motion",
            "string",
            literal(e.motion),
            "",
            r#""constant_velocity" | "constant_acceleration""#,
            "The filter's motion model.",
        )
        .section("[estimator]");
    let n = &d.noise;
    let noise = Keys::new("noise.")
        .key(
            "pixel_sigma",
            "float",
            literal(n.pixel_sigma),
            "grey levels",
            "≥ 0",
            "Additive Gaussian image noise (rendered only), a function of (seed, frame, view, pixel) alone, so any window of a frame gets the full frame's noise.",
        )
        .key(
            "full_well",
            "float",
            literal(n.full_well),
            "electrons",
            "≥ 0",
            "Poisson shot noise: the electrons at grey level 255 (0: off; rendered only).",
        )
        .key(
            "centroid_sigma_px",
            "float",
            literal(n.centroid_sigma_px),
            "px",
            "≥ 0",
            "Std of Gaussian jitter on every centroid (x1 and x2; y gets σ/√2, the mean of two rows).",
        )
        .key(
            "drop_prob",
            "float",
            literal(n.drop_prob),
            "",
            "[0, 1]",
            "Probability that a follower's camera frame is lost (the controller keeps what it had).",
        )
        .key(
            "latency_frames",
            "integer",
            literal(n.latency_frames),
            "frames",
            "0..=1000",
            "Measurements reach the controller this many camera frames late.",
        )
        .key(
            "exposure_s",
            "float",
            literal(n.exposure_s),
            "s",
            "≥ 0, ≤ 1/`camera.rate_hz`",
            "Motion blur: each frame averages `blur_subframes` renders spread over the exposure before it (rendered only; 0: sharp).",
        )
        .key(
            "blur_subframes",
            "integer",
            literal(n.blur_subframes),
            "",
            "1..=64",
            "Renders averaged over the exposure.",
        )
        .key(
            "focal_scale",
            "float",
            literal(n.focal_scale),
            "",
            "> 0",
            "Calibration error: the controllers use f̂ = f × this (triangulation, Jacobians, the partial-occlusion test, a `model` m_d); the renderer the true f.",
        )
        .key("baseline_scale", "float", literal(n.baseline_scale), "", "> 0", "Calibration error: B̂ = B × this.")
        .key(
            "assumed_distortion",
            "[float; 5]",
            words("each camera's `camera.distortion`"),
            "",
            "as `camera.distortion`",
            "The lens the extractor undistorts with (both cameras): a calibration error of the lens.",
        )
        .key(
            "principal_point_error",
            "[float, float]",
            literal(n.principal_point_error),
            "px",
            "",
            "The vision side and the controllers believe ĉ = c + this (undistortion, sphere-bias correction, x = u − ĉx).",
        )
        .section("[noise]");
    let r = &d.render;
    let render = Keys::new("render.")
        .key(
            "msaa",
            "integer",
            literal(r.msaa),
            "samples",
            "1 | 4 | 8",
            "Samples per pixel of the pictures of `render` (what the adapter offers).",
        )
        .key(
            "measure_msaa",
            "integer",
            literal(r.measure_msaa),
            "samples",
            "1 | 4 | 8",
            "Samples per pixel of the frames the loop measures: markers carry their exact coverage at 1, so more only smooths the grey link edges, at about 4× the rendering time.",
        )
        .key("overview_width", "integer", literal(r.overview_width), "px", "1..=32768", "Overview image width.")
        .key("overview_height", "integer", literal(r.overview_height), "px", "1..=32768", "Overview image height.")
        .key(
            "extract",
            "string",
            literal(r.extract),
            "",
            r#""auto" | "gpu" | "cpu""#,
            "Where the loop extracts features: `gpu` (the moments shader, ~400 bytes per view read back), `cpu` (the reference extractor on read-back images), `auto` (GPU on a hardware adapter, CPU on a software rasterizer). Image noise and motion blur always use the CPU.",
        )
        .key(
            "pipelined",
            "bool",
            literal(r.pipelined),
            "",
            "",
            "With `noise.latency_frames` ≥ 1, draw frame k + 1 while frame k is read back and extracted: the outputs are identical either way, only faster.",
        )
        .key(
            "roi",
            "bool",
            literal(r.roi),
            "",
            "",
            "Region-of-interest rendering in the closed loop: once a view's markers are found, only windows around where they will be are rendered, read back and extracted (docs/design.md §9). The measurements are identical either way, only faster.",
        )
        .key(
            "roi_full_every",
            "integer",
            literal(r.roi_full_every),
            "frames",
            "1..=1000000",
            "With `roi`, every n-th camera frame is measured whole, where markers that enter a view are found (1: every frame whole).",
        )
        .section("[render]");
    let metrics = Keys::new("metrics.")
        .key(
            "window",
            "[float, float] or [float]",
            words("the second half of the run"),
            "s",
            "0 ≤ t0 < t1",
            "`[t0, t1]` or `[t0]` (to the end): the window summary.json's `steady_*` figures and sweep.csv's `max_steady_containment_rms_m` are taken over (the camera frames with t0 ≤ t ≤ t1).",
        )
        .section("[metrics]");
    let leader = Keys::new("leader.*.")
        .key(
            "id",
            "string",
            words("required"),
            "",
            "unique, printable",
            "The leader's name.",
        )
        .key(
            "base",
            "[float, float]",
            words("required"),
            "m",
            "",
            "Its arm's base in the world plane.",
        )
        .key(
            "tip0",
            "[float, float]",
            words("required"),
            "m",
            "within reach",
            "The centre of its tip's path.",
        )
        .key(
            "elbow",
            "string",
            literal(default_elbow()),
            "",
            r#""up" | "down""#,
            "The inverse-kinematics branch: the elbow above the base–tip line, or below.",
        )
        .key(
            "amplitude",
            "[float, float]",
            literal(default_amplitude()),
            "m",
            "the path within reach",
            "tip = tip0 + amplitude ∘ sin(omega t + phase).",
        )
        .key(
            "omega",
            "[float, float]",
            literal(default_omega()),
            "rad/s",
            "",
            "ω of the tip's path.",
        )
        .key(
            "phase",
            "[float, float]",
            literal([0.0; 2]),
            "rad",
            "",
            "Phase of the tip's path.",
        )
        .section("[[leader]]");
    let follower = Keys::new("follower.*.")
        .key(
            "id",
            "string",
            words("required"),
            "",
            "unique, printable",
            "The follower's name.",
        )
        .key(
            "tip0",
            "[float, float]",
            words("required"),
            "m",
            "",
            "Its tip at t = 0.",
        )
        .key(
            "q0_deg",
            "[float, float]",
            words("required"),
            "deg",
            "",
            "Its joint angles at t = 0; its base is tip0 − FK(q0).",
        )
        .key(
            "law",
            "string",
            words("`controller.law`"),
            "",
            LAWS,
            "This follower's law.",
        )
        .key(
            "estimator",
            "string",
            words("`controller.estimator`"),
            "",
            ESTIMATORS,
            "This follower's estimator.",
        )
        .section("[[follower]]");
    let edge = Keys::new("edge.*.")
        .key(
            "from",
            "string",
            words("required"),
            "",
            "a robot's id",
            "The robot observed.",
        )
        .key(
            "to",
            "string",
            words("required"),
            "",
            "a follower's id, not `from`",
            "The follower that observes it.",
        )
        .key(
            "weight",
            "float",
            literal(default_weight()),
            "",
            "> 0",
            "The edge's weight in the target point (6).",
        )
        .section("[[edge]]");
    vec![
        top, arm, camera, marker, plant, controller, estimator, noise, render, metrics, leader, follower, edge,
    ]
}

/// Every key, flat.
pub fn all_keys() -> Vec<KeyDoc> {
    reference().into_iter().flat_map(|s| s.keys).collect()
}

/// `stereoservo keys`: one key per line, its type, default and unit, then
/// what it does.
pub fn plain() -> String {
    let mut out = String::new();
    for section in reference() {
        for k in section.keys {
            let mut head = format!("{} ({}, default {}", k.key, k.ty, k.default);
            if !k.unit.is_empty() {
                head += &format!(", {}", k.unit);
            }
            if !k.range.is_empty() {
                head += &format!("; {}", k.range);
            }
            out += &format!("{head})\n    {}\n", k.doc);
        }
    }
    out
}

/// `stereoservo keys --markdown`: `docs/scenario.md`.
pub fn markdown() -> String {
    let cell = |s: &str| s.replace('|', "\\|");
    let mut out = String::from(
        "# Scenario keys\n\n\
         <!-- Generated by `cargo run --release -- keys --markdown > docs/scenario.md`; \
         edit src/scenario/keys.rs, not this file. -->\n\n\
         Every key a scenario file accepts, with its default (the value taken when \
         the key is absent). Any of them can be changed from the command line with \
         `--set KEY=VALUE` (a TOML literal; a bare word is a string), where `*` is an \
         entry's id or 1-based position: `--set leader.L2.omega=[0.2,0.1]`. Lengths \
         in metres, angles in radians except keys ending in `_deg`, pixels with \
         OpenCV's convention (u = column, v = row, pixel centres at integers). The \
         file format, the robots and the graph are described in \
         [guide.md](guide.md#scenario-files).\n",
    );
    for section in reference() {
        let title = if section.table.is_empty() {
            "Top level".to_string()
        } else {
            format!("`{}`", section.table)
        };
        out += &format!(
            "\n## {title}\n\n| key | type | default | unit | accepts | what it does |\n|---|---|---|---|---|---|\n"
        );
        for k in section.keys {
            out += &format!(
                "| `{}` | {} | {} | {} | {} | {} |\n",
                k.key,
                cell(k.ty),
                match &k.default {
                    DefaultValue::Literal(l) => format!("`{l}`"),
                    DefaultValue::Words(w) => cell(w),
                },
                cell(k.unit),
                cell(k.range),
                cell(k.doc)
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::collections::BTreeSet;

    use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};

    use super::*;
    use crate::scenario::{BUILTIN_NAMES, Override, Scenario, builtin_source};

    /// A deserializer that answers every request with a value of the type
    /// asked for and records the field names of every struct on the way:
    /// handed to `RawScenario::deserialize`, it lists every key the parser
    /// accepts, however deep (the same `FIELDS` serde's derive refuses
    /// unknown keys with).
    struct Probe<'a> {
        path: String,
        found: &'a RefCell<BTreeSet<String>>,
    }

    impl<'a> Probe<'a> {
        fn at(&self, name: &str) -> Probe<'a> {
            let path = if self.path.is_empty() {
                name.to_string()
            } else {
                format!("{}.{name}", self.path)
            };
            Probe {
                path,
                found: self.found,
            }
        }
    }

    /// toml's `Spanned` deserializes as a struct of these fields.
    const SPANNED: &str = "$__serde_spanned_private_Spanned";

    struct Fields<'a> {
        probe: Probe<'a>,
        fields: &'static [&'static str],
        next: usize,
    }

    impl<'de> MapAccess<'de> for Fields<'_> {
        type Error = de::value::Error;
        fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Self::Error> {
            match self.fields.get(self.next) {
                Some(f) => seed.deserialize(de::value::BorrowedStrDeserializer::new(f)).map(Some),
                None => Ok(None),
            }
        }
        fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Self::Error> {
            let field = self.fields[self.next];
            self.next += 1;
            seed.deserialize(self.probe.at(field))
        }
    }

    struct Elements<'a> {
        probe: &'a Probe<'a>,
        left: usize,
    }

    impl<'de> SeqAccess<'de> for Elements<'_> {
        type Error = de::value::Error;
        fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, Self::Error> {
            if self.left == 0 {
                return Ok(None);
            }
            self.left -= 1;
            seed.deserialize(Probe {
                path: self.probe.path.clone(),
                found: self.probe.found,
            })
            .map(Some)
        }
    }

    impl<'de> de::Deserializer<'de> for Probe<'_> {
        type Error = de::value::Error;

        fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            // Only the choices that take a bare `true` ask for "any".
            v.visit_str("true")
        }
        fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_bool(true)
        }
        fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_u64(1)
        }
        fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_u32(1)
        }
        fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_f64(1.0)
        }
        fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_str("x")
        }
        fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_str("x")
        }
        fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_some(self)
        }
        fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
            v.visit_seq(Elements { probe: &self, left: 1 })
        }
        fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, Self::Error> {
            v.visit_seq(Elements {
                probe: &self,
                left: len,
            })
        }
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            name: &'static str,
            fields: &'static [&'static str],
            v: V,
        ) -> Result<V::Value, Self::Error> {
            if name == SPANNED {
                // The value inside a span is the key itself.
                return v.visit_map(Fields {
                    probe: Probe {
                        path: format!("{}\u{0}", self.path),
                        found: self.found,
                    },
                    fields,
                    next: 0,
                });
            }
            let mut found = self.found.borrow_mut();
            for f in fields {
                found.insert(self.at(f).path);
            }
            drop(found);
            v.visit_map(Fields {
                probe: self,
                fields,
                next: 0,
            })
        }
        fn deserialize_enum<V: Visitor<'de>>(
            self,
            _name: &'static str,
            variants: &'static [&'static str],
            v: V,
        ) -> Result<V::Value, Self::Error> {
            v.visit_enum(variants[0].into_deserializer())
        }

        serde::forward_to_deserialize_any! {
            i8 i16 i32 i64 i128 u8 u16 u128 f32 char bytes byte_buf unit unit_struct
            newtype_struct tuple_struct map identifier ignored_any
        }
    }

    /// The dotted keys the parser accepts, entries of arrays of tables as
    /// `leader.*.omega`; the ones that are tables themselves left out.
    fn parser_keys() -> BTreeSet<String> {
        let found = RefCell::new(BTreeSet::new());
        <RawScenario as serde::Deserialize>::deserialize(Probe {
            path: String::new(),
            found: &found,
        })
        .expect("the probe answers every request");
        let all = found.into_inner();
        let tables: BTreeSet<&str> = [
            "arm",
            "camera",
            "marker",
            "plant",
            "controller",
            "noise",
            "render",
            "metrics",
            "estimator",
            "leader",
            "follower",
            "edge",
        ]
        .into();
        all.iter()
            .filter(|k| !k.contains('\u{0}') && !tables.contains(k.as_str()))
            .map(|k| {
                let mut parts: Vec<&str> = k.split('.').collect();
                if matches!(parts[0], "leader" | "follower" | "edge") {
                    parts.insert(1, "*");
                }
                parts.join(".")
            })
            .collect()
    }

    fn documented() -> BTreeSet<String> {
        all_keys().into_iter().map(|k| k.key).collect()
    }

    #[test]
    fn every_key_the_parser_accepts_is_documented_and_every_documented_key_exists() {
        let parser = parser_keys();
        let docs = documented();
        let undocumented: Vec<_> = parser.difference(&docs).collect();
        let unknown: Vec<_> = docs.difference(&parser).collect();
        assert!(
            undocumented.is_empty(),
            "keys without a doc in src/scenario/keys.rs: {undocumented:?}"
        );
        assert!(
            unknown.is_empty(),
            "documented keys the parser does not know: {unknown:?}"
        );
        assert!(parser.len() > 90, "the probe found only {} keys", parser.len());
    }

    #[test]
    fn every_documented_key_is_taken_by_set() {
        let paper = Scenario::paper();
        for k in all_keys() {
            let key = k.key.replace('*', "1");
            let value = match &k.default {
                DefaultValue::Literal(l) => l.clone(),
                DefaultValue::Words(_) => match k.ty {
                    "float" => "0.5".into(),
                    "string" => "\"x\"".into(),
                    "[float; 5]" => "[0.0, 0.0, 0.0, 0.0, 0.0]".into(),
                    _ => "[0.0, 0.0]".into(),
                },
            };
            if let Err(e) = paper.with_overrides(&[Override::set(&key, value.parse::<toml_edit::Value>().unwrap())]) {
                let message = e.to_string();
                assert!(!message.contains("unknown field"), "--set {key}={value}: {message}");
            }
        }
    }

    #[test]
    fn every_key_of_the_built_in_scenarios_is_documented() {
        let docs = documented();
        for name in BUILTIN_NAMES {
            let doc: toml_edit::DocumentMut = builtin_source(name).unwrap().parse().unwrap();
            let mut keys = Vec::new();
            for (table, item) in doc.iter() {
                match item {
                    toml_edit::Item::Table(t) => keys.extend(t.iter().map(|(k, _)| format!("{table}.{k}"))),
                    toml_edit::Item::ArrayOfTables(a) => {
                        for t in a.iter() {
                            keys.extend(t.iter().map(|(k, _)| format!("{table}.*.{k}")));
                        }
                    }
                    _ => keys.push(table.to_string()),
                }
            }
            assert!(keys.len() > 20, "{name}: {keys:?}");
            for k in keys {
                assert!(docs.contains(&k), "{name}.toml's `{k}` is not in the reference");
            }
        }
    }

    /// The backquoted names after "expected" in serde's message for an
    /// unknown variant.
    fn expected_names(message: &str) -> Vec<String> {
        let tail = message
            .split("expected")
            .nth(1)
            .unwrap_or_else(|| panic!("no choices in {message:?}"));
        tail.split('`').skip(1).step_by(2).map(str::to_string).collect()
    }

    #[test]
    fn the_choices_are_spelt_as_the_parser_spells_them() {
        let paper = Scenario::paper();
        let mut checked = 0;
        for k in all_keys() {
            let Some(choices) = k.range.split_once('"').map(|(head, _)| head) else {
                continue;
            };
            let list = &k.range[choices.len()..];
            let documented: Vec<String> = list.split('"').skip(1).step_by(2).map(str::to_string).collect();
            let key = k.key.replace('*', "1");
            let value = if k.ty.starts_with("list") {
                "[\"nope\"]"
            } else {
                "\"nope\""
            };
            let err = paper
                .with_overrides(&[Override::set(&key, value.parse::<toml_edit::Value>().unwrap())])
                .expect_err(&key)
                .to_string();
            let mut expected = expected_names(&err);
            let mut documented_sorted = documented.clone();
            expected.sort();
            documented_sorted.sort();
            assert_eq!(documented_sorted, expected, "{key}: {err}");
            checked += 1;
        }
        assert!(checked >= 12, "{checked}");
    }
}
