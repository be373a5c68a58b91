//! The scenario's plain-configuration tables, deserialized as they are
//! (each field listed once: its doc, its default, its check): `[noise]`
//! ([`NoiseParams`]), `[render]` ([`RenderOptions`]), and the loop's
//! choices for the controller: between frames ([`BetweenFrames`]), the
//! set-point ([`Desired`]), the feedback ([`Feedback`]), the target
//! velocity ([`VelocitySource`]); and the statistics' window
//! ([`MetricsWindow`]).

use serde::Deserialize;

use crate::model::kinematics::{ArmGeometry, StereoMount};

/// The `[noise]` table: sensor and calibration errors. Default: all off.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseParams {
    /// Std of additive Gaussian noise on rendered images, 8-bit grey levels.
    pub pixel_sigma: f64,
    /// Full-well capacity for Poisson shot noise, electrons at grey level
    /// 255 (a pixel at level g holds g/255 of it); 0 = no shot noise.
    pub full_well: f64,
    /// Std of Gaussian jitter on every view's centroid coordinates (u, v),
    /// px, added before stereo matching; with the `area` model, at a marker
    /// `centroid_sigma_distance_m` away.
    pub centroid_sigma_px: f64,
    /// Whether the jitter depends on the blob's area. Default `constant`.
    pub centroid_sigma_model: CentroidSigmaModel,
    /// The distance (on the optical axis) of the marker whose image area
    /// `centroid_sigma_px` is stated at, m (`area` model). Default 0.5.
    pub centroid_sigma_distance_m: f64,
    /// Probability that a camera frame of a follower is lost (the
    /// controller keeps what it had).
    pub drop_prob: f64,
    /// Measurements reach the controller this many camera frames late.
    pub latency_frames: u32,
    /// Exposure time, s: each frame averages `blur_subframes` renders
    /// spread over the `exposure_s` before it (motion blur). 0 = sharp.
    pub exposure_s: f64,
    /// Sub-frames averaged over the exposure. Default 1.
    pub blur_subframes: u32,
    /// The controller's f̂ = f × this (calibration error). Default 1.
    pub focal_scale: f64,
    /// The controller's B̂ = B × this. Default 1.
    pub baseline_scale: f64,
    /// The lens `[k1, k2, p1, p2, k3]` the extractor undistorts with (both
    /// cameras); `None` (the default): each camera's true
    /// `camera.distortion`. A wrong one is a calibration error.
    pub assumed_distortion: Option<[f64; 5]>,
    /// Error of the principal point the vision side and the controller
    /// believe, (du, dv) px: their ĉ = c + this. Default (0, 0).
    pub principal_point_error: [f64; 2],
    /// Kinematic calibration error: the followers believe their links
    /// l̂_k = l_k × this (k = 1, 2). Default (1, 1).
    pub link_length_scale: [f64; 2],
    /// Hand-eye calibration error: the followers believe their cameras at
    /// Ẑ_d = Z_d + this[0] behind the tip and ẑ_L = z_L + this[1] above the
    /// arm plane, m. Default (0, 0).
    pub camera_offset_error_m: [f64; 2],
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self {
            pixel_sigma: 0.0,
            full_well: 0.0,
            centroid_sigma_px: 0.0,
            centroid_sigma_model: CentroidSigmaModel::Constant,
            centroid_sigma_distance_m: 0.5,
            drop_prob: 0.0,
            latency_frames: 0,
            exposure_s: 0.0,
            blur_subframes: 1,
            focal_scale: 1.0,
            baseline_scale: 1.0,
            assumed_distortion: None,
            principal_point_error: [0.0; 2],
            link_length_scale: [1.0; 2],
            camera_offset_error_m: [0.0; 2],
        }
    }
}

impl NoiseParams {
    /// Whether read or shot noise is added to the rendered images.
    pub fn adds_image_noise(&self) -> bool {
        self.pixel_sigma > 0.0 || self.full_well > 0.0
    }

    /// Whether a frame averages sub-frames over an exposure.
    pub fn blurs(&self) -> bool {
        self.exposure_s > 0.0 && self.blur_subframes > 1
    }

    /// The arm a follower believes it has: the true one's links ×
    /// `link_length_scale`.
    pub fn believed_arm(&self, arm: &ArmGeometry) -> ArmGeometry {
        let [s1, s2] = self.link_length_scale;
        ArmGeometry {
            l1: arm.l1 * s1,
            l2: arm.l2 * s2,
        }
    }

    /// The camera mount a follower believes it has: the true one's Z_d and
    /// z_L offset by `camera_offset_error_m`, B̂ = B × `baseline_scale`.
    pub fn believed_mount(&self, mount: &StereoMount) -> StereoMount {
        let [dz_d, dz_l] = self.camera_offset_error_m;
        StereoMount {
            behind_tip: mount.behind_tip + dz_d,
            height: mount.height + dz_l,
            baseline: mount.baseline * self.baseline_scale,
        }
    }

    /// Whether anything acts on the rendered pixels.
    pub fn touches_pixels(&self) -> bool {
        self.adds_image_noise() || self.blurs()
    }

    /// The table's own checks; `camera_period` = 1/`camera.rate_hz`, s.
    pub(super) fn check(&self, camera_period: f64) -> Result<(), String> {
        use super::validate::{finite, non_negative, positive};
        non_negative("noise.pixel_sigma", self.pixel_sigma)?;
        non_negative("noise.centroid_sigma_px", self.centroid_sigma_px)?;
        positive("noise.centroid_sigma_distance_m", self.centroid_sigma_distance_m)?;
        finite("noise.drop_prob", &[self.drop_prob])?;
        if !(0.0..=1.0).contains(&self.drop_prob) {
            return Err(format!("`noise.drop_prob` must be in [0, 1], got {}", self.drop_prob));
        }
        if self.latency_frames > 1000 {
            return Err(format!(
                "`noise.latency_frames` must be at most 1000, got {}",
                self.latency_frames
            ));
        }
        non_negative("noise.full_well", self.full_well)?;
        non_negative("noise.exposure_s", self.exposure_s)?;
        positive("noise.focal_scale", self.focal_scale)?;
        positive("noise.baseline_scale", self.baseline_scale)?;
        finite("noise.principal_point_error", &self.principal_point_error)?;
        for s in self.link_length_scale {
            positive("noise.link_length_scale", s)?;
        }
        finite("noise.camera_offset_error_m", &self.camera_offset_error_m)?;
        if self.blur_subframes == 0 || self.blur_subframes > 64 {
            return Err(format!(
                "`noise.blur_subframes` must be in 1..=64, got {}",
                self.blur_subframes
            ));
        }
        if self.exposure_s > camera_period {
            return Err(format!(
                "`noise.exposure_s` ({} s) exceeds the camera period 1/rate_hz ({} s)",
                self.exposure_s, camera_period
            ));
        }
        Ok(())
    }
}

/// The `[render]` table.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderOptions {
    /// Samples per pixel of the pictures (`render`): 1 (no antialiasing),
    /// 4 or 8 (what the adapter supports). Default 4.
    pub msaa: u32,
    /// Samples per pixel of the frames the controllers measure in the
    /// closed loop. Default 1: markers carry their exact coverage at any
    /// sample count (the impostors), and the grey link edges that MSAA
    /// smooths do not enter the measurement, so 4× would only cost time
    /// (about 4× the rendering time on llvmpipe).
    pub measure_msaa: u32,
    /// Overview image size, px. Default 800 × 800.
    pub overview_width: u32,
    pub overview_height: u32,
    /// Where the closed loop extracts its features. Default auto.
    pub extract: Extraction,
    /// Whether the closed loop draws a frame while the one before it is
    /// still being read and measured, where `[noise] latency_frames` ≥ 1
    /// allows it (a frame used at once cannot wait). The measurements are
    /// the same either way. Default true.
    pub pipelined: bool,
    /// Region-of-interest tracking in the closed loop: after a marker is
    /// found, only windows around where it will be are rendered, read
    /// back and extracted, with whole frames where they are needed (docs/
    /// design.md §9). The measurements are the same either way. Default
    /// true.
    pub roi: bool,
    /// With `roi`, every n-th camera frame is rendered whole (markers
    /// that enter a view are found there). Default 10; 1 renders every
    /// frame whole.
    pub roi_full_every: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            msaa: 4,
            measure_msaa: 1,
            overview_width: 800,
            overview_height: 800,
            extract: Extraction::Auto,
            pipelined: true,
            roi: true,
            roi_full_every: 10,
        }
    }
}

impl RenderOptions {
    /// The table's own checks; `max_side` bounds the overview, px.
    pub(super) fn check(&self, max_side: u32) -> Result<(), String> {
        for (key, n) in [("render.msaa", self.msaa), ("render.measure_msaa", self.measure_msaa)] {
            if !matches!(n, 1 | 4 | 8) {
                return Err(format!("`{key}` must be 1, 4 or 8, got {n}"));
            }
        }
        if self.roi_full_every == 0 || self.roi_full_every > 1_000_000 {
            return Err(format!(
                "`render.roi_full_every` must be in 1..=1000000 frames, got {}",
                self.roi_full_every
            ));
        }
        for (key, side) in [
            ("render.overview_width", self.overview_width),
            ("render.overview_height", self.overview_height),
        ] {
            if side == 0 || side > max_side {
                return Err(format!("`{key}` must be in 1..={max_side} px, got {side}"));
            }
        }
        Ok(())
    }
}

/// How centroid jitter depends on the blob (`[noise] centroid_sigma_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CentroidSigmaModel {
    /// `centroid_sigma_px` whatever the blob. Default.
    #[default]
    Constant,
    /// σ √(A_ref / A): A the blob's area, A_ref the image area of the
    /// marker `centroid_sigma_distance_m` away on the optical axis (a
    /// centroid of N noisy pixels scatters as 1/√N, so σ grows with
    /// distance).
    Area,
}

/// Where the rendered measurement finds the marker blobs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Extraction {
    /// GPU moments on a hardware adapter, the CPU extractor on a software
    /// rasterizer (llvmpipe, lavapipe), where the "GPU" is the same CPU
    /// and the CPU extractor is over ten times faster (`stereoservo
    /// bench`: 0.24 vs 3.9 ms per view on llvmpipe).
    #[default]
    Auto,
    /// `shaders/moments.wgsl`: only the per-robot sums are read back; the
    /// images only on frames an output needs and for views the moments
    /// cannot settle. Runs with image noise or motion blur, which act on
    /// host images, use the CPU.
    Gpu,
    /// The CPU extractor (the reference) on every image read back.
    Cpu,
}

/// Where the desired features m_d come from (`[controller] desired`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Desired {
    /// The own marker as the follower's own cameras measure it, so that
    /// the equilibrium puts the tip on the target whatever f̂, B̂ are.
    /// Default.
    #[default]
    Taught,
    /// Computed from the rig's dimensions with the controller's f̂, B̂.
    Model,
    /// The exact image of the own marker through the follower's true
    /// cameras (pinhole, true f and B) at every frame: the set-point with
    /// no measurement in it, for ablations of where the noise enters.
    True,
}

/// Where the target features m in e = m_d − m come from (`[controller]
/// feedback`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedback {
    /// The target point (6)–(7) of the measured neighbours. Default.
    #[default]
    Measured,
    /// The target point of the same neighbours at their true positions
    /// when the frame was taken, through the true cameras (what an exact
    /// sensor would report; sight, holds, drops and latency as measured):
    /// the feedback with no measurement noise in it, for ablations.
    True,
}

/// The choices whose value may be the word `true`: `--set
/// controller.feedback=true` reads a bare `true` as TOML's boolean, which
/// is taken as the string "true" (and `false` is refused naming the
/// accepted values).
macro_rules! deserialize_with_true {
    ($ty:ident, { $($name:literal => $variant:ident),+ $(,)? }) => {
        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct Visitor;
                const NAMES: &[&str] = &[$($name),+];
                impl serde::de::Visitor<'_> for Visitor {
                    type Value = $ty;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        write!(f, "one of {}", NAMES.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", "))
                    }
                    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<$ty, E> {
                        match v {
                            $($name => Ok($ty::$variant),)+
                            _ => Err(E::unknown_variant(v, NAMES)),
                        }
                    }
                    fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<$ty, E> {
                        if v {
                            self.visit_str("true")
                        } else {
                            Err(E::invalid_value(serde::de::Unexpected::Bool(v), &self))
                        }
                    }
                }
                d.deserialize_any(Visitor)
            }
        }
    };
}

deserialize_with_true!(Desired, { "taught" => Taught, "model" => Model, "true" => True });
deserialize_with_true!(Feedback, { "measured" => Measured, "true" => True });

/// Where the target velocity V_o of (11) comes from (`[controller]
/// velocity`).
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VelocitySource {
    /// Estimated from the measured neighbour positions, in analytic and
    /// rendered runs alike. Default.
    #[default]
    Estimated,
    /// The true neighbour velocity (analytic runs only: an oracle, for
    /// studies of the law itself).
    Exact,
}

/// What the controller uses between camera frames.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BetweenFrames {
    /// Keep the last frame's target features (zero-order hold). Default.
    #[default]
    Hold,
    /// Integrate ṁ = J q̇ + J_o V_o from the last frame (10).
    Predict,
}

/// The window the steady-state statistics are taken over (`[metrics]
/// window`, s), as the file gives it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum MetricsWindow {
    /// The second half of the run. Default.
    #[default]
    SecondHalf,
    /// `[t0]`: from t0 to the end of the run.
    From(f64),
    /// `[t0, t1]`.
    Between(f64, f64),
}

impl MetricsWindow {
    /// `[metrics] window`'s value, checked: one or two finite times,
    /// 0 ≤ t0 < t1.
    pub(super) fn from_values(values: &[f64]) -> Result<Self, String> {
        use super::validate::{finite, non_negative};
        finite("metrics.window", values)?;
        match *values {
            [t0] => {
                non_negative("metrics.window", t0)?;
                Ok(Self::From(t0))
            }
            [t0, t1] => {
                non_negative("metrics.window", t0)?;
                if t1 <= t0 {
                    return Err(format!(
                        "`metrics.window` = [{t0}, {t1}] must end after it starts (t1 > t0)"
                    ));
                }
                Ok(Self::Between(t0, t1))
            }
            _ => Err(format!(
                "`metrics.window` must be [t0, t1] or [t0] (s, to the end of the run), got {} values",
                values.len()
            )),
        }
    }

    /// [t0, t1] for a run of `duration` s (t1 at most the duration).
    pub fn resolve(&self, duration: f64) -> [f64; 2] {
        match *self {
            Self::SecondHalf => [0.5 * duration, duration],
            Self::From(t0) => [t0, duration],
            Self::Between(t0, t1) => [t0, t1.min(duration)],
        }
    }
}
