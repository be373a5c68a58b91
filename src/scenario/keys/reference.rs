//! The reference itself: every key, table by table.

use super::{Keys, Section, literal, words};
use crate::model::control::BaselineGains;
use crate::scenario::raw::{RawScenario, default_amplitude, default_elbow, default_omega, default_weight};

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
            "line_time_s",
            "float",
            literal(c.line_time_s),
            "s",
            "0..=0.001",
            "Rolling shutter: row v is exposed at t + (v − (height − 1)/2) × line_time_s, t the frame's time stamp (its centre row's), and rendered so row by row, each moving thing where it was then (analytic runs measure the same centroid); 0 = a global shutter. E.g. 30e-6 for a 640-row sensor read in ~19 ms. The frame is measured from its stamp like a global shutter's, so the rows below the centre are read up to (height − 1)/2 line times after it: `noise.latency_frames` models waiting for the readout.",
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
        .key(
            "encoder_counts_per_rev",
            "integer",
            words("none (exact)"),
            "",
            "4..=4294967295",
            "The joints' encoders: the controller reads each angle to the nearest 2π/N and takes q̇ from the readings (a backward difference low-passed over 5 ms, docs/guide.md, *Encoders*), not from the truth; timeseries.csv's `q`, `dq` are then the readings.",
        )
        .key(
            "encoder_noise_rad",
            "float",
            literal(p.encoder_noise_rad),
            "rad",
            "≥ 0",
            "Std of Gaussian noise added to each angle before the encoder quantises it (with no counts: read exactly but for it).",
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
            "Std of Gaussian jitter on each view's centroid (u and v), added before stereo matching so the row check (widened by 4σ) and the area test see it; x1 and x2 get σ, y (the mean of the two rows) σ/√2. Analytic and rendered runs draw the same noise, the own marker included.",
        )
        .key(
            "centroid_sigma_model",
            "string",
            literal(n.centroid_sigma_model),
            "",
            r#""constant" | "area""#,
            "`area`: σ × √(A_ref / A) for a blob of area A, A_ref the marker's image area `centroid_sigma_distance_m` away on the optical axis (jitter that grows with distance).",
        )
        .key(
            "centroid_sigma_distance_m",
            "float",
            literal(n.centroid_sigma_distance_m),
            "m",
            "> `marker.radius`",
            "Where `centroid_sigma_px` is stated with the `area` model.",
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
            "Calibration error: the followers use f̂ = f × this (the extractor's undistortion and sphere-bias correction, triangulation, Jacobians, the partial-occlusion test, a `model` m_d); the renderer the true f.",
        )
        .key("baseline_scale", "float", literal(n.baseline_scale), "", "> 0", "Calibration error: B̂ = B × this.")
        .key(
            "link_length_scale",
            "[float, float]",
            literal(n.link_length_scale),
            "",
            "each > 0",
            "Kinematic calibration error: the followers believe their links l̂ = (l1 × s1, l2 × s2), in their cameras' poses (ego-motion), J_i and a `model` m_d; the plant and the renderer keep the true ones.",
        )
        .key(
            "camera_offset_error_m",
            "[float, float]",
            literal(n.camera_offset_error_m),
            "m",
            "Ẑ_d > 0, ẑ_L above the markers",
            "Hand-eye calibration error: the followers believe their cameras at Ẑ_d = Z_d + this[0] behind the tip and ẑ_L = z_L + this[1] above the arm plane (poses, J_i, a `model` m_d).",
        )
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
