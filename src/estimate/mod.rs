//! What a follower makes of one neighbour from its measurements: where the
//! neighbour is and how fast it moves now, the velocity fed forward
//! through (12) and the point that enters the target point (6). One
//! [`Estimator`] per follower and neighbour; the loop (`crate::sim`)
//! knows only the trait, as it knows laws only through
//! [`crate::control::Controller`].
//!
//! Built in (`[controller] estimator`): [`Window`], a least-squares
//! quadratic over the last `velocity_window_s` seconds (the default);
//! [`Kalman`], a constant-velocity filter in the world frame with the
//! stereo measurement's own covariance, which fuses a late measurement at
//! the time it was taken and predicts through losses; [`Exact`], the
//! neighbour's true velocity (an oracle; `velocity = "exact"`).
//!
//! Frames: a follower reconstructs what it measured in its base frame with
//! its own kinematics, which for a planar arm on a known base is the world
//! frame: a [`Fix`] carries the triangulated point both in the left camera
//! frame it was taken in and in the world, with its covariance.

mod exact;
mod kalman;
mod window;

pub use exact::Exact;
pub use kalman::{Kalman, KalmanParams, MIN_PIXEL_SIGMA_PX, Motion};
pub use window::Window;

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::model::kinematics::CameraPose;
use crate::model::stereo::{StereoObservation, StereoParams, features_of_point, object_jacobian, triangulate};

/// One measurement of a neighbour, as the follower reconstructs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// When the frame was taken, s (with latency, frames earlier than now).
    pub t: f64,
    /// The stereo features measured, px.
    pub observation: StereoObservation,
    /// The marker centre triangulated with the follower's calibration, in
    /// its left camera frame at capture, m.
    pub point: Vector3<f64>,
    /// The follower's left camera at capture, from its own kinematics.
    pub pose: CameraPose,
    /// The same point in the world frame, m.
    pub position: Vector3<f64>,
    /// The follower's f̂, B̂ and the centroid noise it believes, px: what
    /// [`Fix::covariance`] needs.
    pub stereo: StereoParams,
    pub pixel_sigma: f64,
}

impl Fix {
    /// The fix of `observation`, taken at `t` by the camera at `pose`, with
    /// independent centroid errors of `pixel_sigma` px on x1 and x2 (and
    /// `pixel_sigma`/√2 on y, the mean of the two rows).
    pub fn new(
        t: f64,
        observation: StereoObservation,
        stereo: &StereoParams,
        pose: &CameraPose,
        pixel_sigma: f64,
    ) -> Self {
        let point = triangulate(stereo, &observation.features());
        Self {
            t,
            observation,
            point,
            pose: *pose,
            position: pose.to_world(&point),
            stereo: *stereo,
            pixel_sigma,
        }
    }

    /// The position's covariance in the world frame, m²: the pixel
    /// covariance through the triangulation's Jacobian
    /// ([`position_covariance`]). Computed on demand: `window` and `exact`
    /// never ask.
    pub fn covariance(&self) -> Option<Matrix3<f64>> {
        position_covariance(&self.stereo, &self.pose, &self.observation.features(), self.pixel_sigma)
    }

    /// The measurement linearised about a prediction `position` (world,
    /// m), as a filter with one takes it: the position p̂ + J (m − m̂)
    /// and the covariance J Σ_m Jᵀ (both in the world; [`position_covariance`]),
    /// with m̂ the prediction's features and J = ∂p/∂m at m̂. The
    /// triangulated point itself is biased under noise (Z = f B/σ, and
    /// E[1/σ̃] > 1/σ), and weighting each one by its own Jacobian favours
    /// those that came out near (depth's variance goes as σ⁻⁴); linearised
    /// at the prediction, neither bias remains: on `paper` at 1 px the
    /// filter's mean position error falls from 0.20 to 0.05 mm (docs/results.md,
    /// *Estimators*). None for a prediction not in front of the camera or
    /// at zero disparity.
    pub fn linearised_at(&self, position: &Vector3<f64>) -> Option<(Vector3<f64>, Matrix3<f64>)> {
        let predicted = self.pose.to_camera(position);
        if predicted[2] <= 0.0 {
            return None;
        }
        let m_hat = features_of_point(&self.stereo, &predicted);
        let j = object_jacobian(&self.stereo, &m_hat).try_inverse()?;
        let point = predicted + j * (self.observation.features() - m_hat);
        let covariance = position_covariance(&self.stereo, &self.pose, &m_hat, self.pixel_sigma)?;
        Some((self.pose.to_world(&point), covariance))
    }
}

/// The world-frame covariance of a point triangulated (3) from features
/// m = (x1, y, σ) whose (x1, x2, y) have independent errors of σ on x1 and x2 and σ/√2 on y:
/// Σ_c = J Σ_m Jᵀ, with Σ_m the covariance of m = (x1, y, σ = x1 − x2) and
/// J = ∂(X, Y, Z)/∂m the triangulation's Jacobian, the inverse of J_o of
/// (5) (the features' response to the point's motion); rotated into the
/// world. Depth, Z = f B/σ, takes Z/σ times the disparity's error: at
/// Z = 0.4 m, f = 400 px and B = 0.06 m, 1 px gives ~10 mm in depth
/// against ~1 mm laterally.
pub fn position_covariance(
    stereo: &StereoParams,
    pose: &CameraPose,
    features: &Vector3<f64>,
    pixel_sigma: f64,
) -> Option<Matrix3<f64>> {
    // J_o is singular only at zero disparity: a point at infinity, which no
    // finite covariance describes.
    let j = object_jacobian(stereo, features).try_inverse()?;
    let s2 = pixel_sigma * pixel_sigma;
    // (x1, y, σ) = T (x1, x2, y): x1 and σ share x1's error.
    let sigma_m = Matrix3::new(s2, 0.0, s2, 0.0, 0.5 * s2, 0.0, s2, 0.0, 2.0 * s2);
    let c = pose.covariance_to_world(&(j * sigma_m * j.transpose()));
    c.iter().all(|v| v.is_finite()).then_some(c)
}

/// The neighbour's true state when a frame was taken, for the estimators
/// that are handed it ([`Estimator::needs_truth`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Its marker centre in the world, m.
    pub position: Vector3<f64>,
    /// Its velocity in the world, m/s.
    pub velocity: Vector3<f64>,
}

/// What an estimator makes of a neighbour at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The point that enters the target point (6), in the follower's left
    /// camera frame, m: the query's frame for estimators that predict
    /// (`kalman`), the capture's for those that hold a measurement as
    /// taken (`window`, `exact`: the loop's behaviour before estimators
    /// were pluggable).
    pub point: Vector3<f64>,
    /// The velocity fed forward (12) (V_o's part), in the same frame, m/s.
    pub velocity: Vector3<f64>,
    /// The neighbour's position and velocity in the world, m and m/s.
    pub position_world: Vector3<f64>,
    pub velocity_world: Vector3<f64>,
    /// The covariance of (position, velocity) in the world, if the
    /// estimator keeps one.
    pub covariance: Option<Matrix6<f64>>,
}

impl Estimate {
    /// A state in the world (`position`, `velocity`, with their
    /// covariance if known) expressed in the frame of the camera at `pose`:
    /// what an estimator that predicts reports.
    pub fn in_frame(
        pose: &CameraPose,
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        covariance: Option<Matrix6<f64>>,
    ) -> Self {
        Self {
            point: pose.to_camera(&position),
            velocity: pose.rotate_to_camera(&velocity),
            position_world: position,
            velocity_world: velocity,
            covariance,
        }
    }

    /// A measurement as taken, moving at `velocity` (world): what the
    /// estimators that hold a measurement report (`window`, `exact`).
    pub fn held(fix: &Fix, velocity: Vector3<f64>) -> Self {
        Self {
            point: fix.point,
            velocity: fix.pose.rotate_to_camera(&velocity),
            position_world: fix.position,
            velocity_world: velocity,
            covariance: None,
        }
    }

    /// The same point standing still: a lost neighbour's held position.
    pub fn standing_still(&mut self) {
        self.velocity = Vector3::zeros();
        self.velocity_world = Vector3::zeros();
    }

    /// Its normalised estimation error squared against the truth, eᵀ P⁻¹ e
    /// for e = (p̂ − p, v̂ − v) (NaN without an invertible covariance).
    pub fn nees(&self, position: &Vector3<f64>, velocity: &Vector3<f64>) -> f64 {
        nees(
            &self.position_world,
            &self.velocity_world,
            self.covariance.as_ref(),
            position,
            velocity,
        )
    }
}

/// eᵀ P⁻¹ e for e = (p̂ − p, v̂ − v) and P the covariance of (p̂, v̂): χ²
/// with 6 degrees of freedom for a consistent estimator (NaN without an
/// invertible covariance).
pub fn nees(
    p_hat: &Vector3<f64>,
    v_hat: &Vector3<f64>,
    covariance: Option<&Matrix6<f64>>,
    p: &Vector3<f64>,
    v: &Vector3<f64>,
) -> f64 {
    let Some(inv) = covariance.and_then(|c| c.try_inverse()) else {
        return f64::NAN;
    };
    let (dp, dv) = (p_hat - p, v_hat - v);
    let e = nalgebra::Vector6::new(dp[0], dp[1], dp[2], dv[0], dv[1], dv[2]);
    (e.transpose() * inv * e)[0]
}

/// How a follower estimates one neighbour. One instance per follower and
/// neighbour; object safe and `Send`, so a run may hold any mix and a
/// binding (Python) may wrap one.
///
/// At every camera frame the loop hands it the frame's measurement
/// ([`Estimator::measured`]) or says there was none
/// ([`Estimator::missed`]: out of view, occluded), then asks for the state
/// at the current time ([`Estimator::estimate`]). With latency the frame
/// was taken earlier than now; a dropped frame calls neither.
pub trait Estimator: Send {
    /// Its name, as in `[controller] estimator`.
    fn name(&self) -> &str;
    /// Whether it is handed the neighbour's true state with each
    /// measurement (only `exact`).
    fn needs_truth(&self) -> bool {
        false
    }
    /// The neighbour measured in the frame taken at `fix.t`; `truth` is
    /// its true state then, where [`Estimator::needs_truth`].
    fn measured(&mut self, fix: &Fix, truth: Option<&Truth>);
    /// The neighbour not measured in the frame taken at `t`.
    fn missed(&mut self, t: f64);
    /// The neighbour at time `t`, with `pose` the follower's left camera
    /// then; `None` while there is no estimate.
    fn estimate(&mut self, t: f64, pose: &CameraPose) -> Option<Estimate>;
    /// Whether, unseen since `since`, the estimate is too uncertain at `t`
    /// to steer by: the neighbour is then dropped from the target point.
    /// `None` (the default) leaves it to `[controller] lost_hold_s`.
    fn expired(&self, _since: f64, _t: f64) -> Option<bool> {
        None
    }
}

/// The built-in estimators, by `[controller] estimator` name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// [`Window`]. Default.
    #[default]
    Window,
    /// [`Kalman`].
    Kalman,
    /// [`Exact`].
    Exact,
}

impl EstimatorKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Window => "window",
            Self::Kalman => "kalman",
            Self::Exact => "exact",
        }
    }
}

/// What the built-in estimators are set up with (`[controller]
/// velocity_window_s`, the `[estimator]` table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorParams {
    /// The window's length, s.
    pub window_s: f64,
    pub kalman: KalmanParams,
}

/// A built-in estimator of one neighbour.
pub fn build(kind: EstimatorKind, params: &EstimatorParams) -> Box<dyn Estimator> {
    match kind {
        EstimatorKind::Window => Box::new(Window::new(params.window_s)),
        EstimatorKind::Kalman => Box::new(Kalman::new(params.kalman)),
        EstimatorKind::Exact => Box::new(Exact::default()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::stereo::observe_point;

    #[test]
    fn the_position_covariance_is_the_scatter_of_triangulated_jittered_features() {
        use rand::SeedableRng;
        let stereo = StereoParams {
            focal_px: 400.0,
            baseline: 0.06,
        };
        let pose = CameraPose {
            origin: Vector3::new(0.1, 0.2, 0.12),
            cam_from_world: nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.5).into_inner(),
        };
        let point = Vector3::new(-0.05, 0.03, 0.4);
        let obs = observe_point(&stereo, &point);
        let sigma = 1.0;
        let predicted = position_covariance(&stereo, &pose, &obs.features(), sigma).unwrap();
        use rand_distr::Distribution;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = rand_distr::Normal::new(0.0, sigma).unwrap();
        let n = 40_000;
        let samples: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                let jittered = StereoObservation {
                    x1: obs.x1 + noise.sample(&mut rng),
                    x2: obs.x2 + noise.sample(&mut rng),
                    y: obs.y + noise.sample(&mut rng) / std::f64::consts::SQRT_2,
                };
                Fix::new(0.0, jittered, &stereo, &pose, sigma).position
            })
            .collect();
        let mean = samples.iter().sum::<Vector3<f64>>() / n as f64;
        let scatter = samples
            .iter()
            .map(|p| (p - mean) * (p - mean).transpose())
            .sum::<Matrix3<f64>>()
            / n as f64;
        // Linearised against sampled: within a few percent (the depth's
        // 1/σ is curved).
        let rel = (scatter - predicted).norm() / predicted.norm();
        assert!(rel < 0.05, "{rel}: {scatter} vs {predicted}");
        // Depth dominates: 9.4 mm against 2.0 and 1.0 mm at 0.4 m.
        let c = pose.cam_from_world * predicted * pose.cam_from_world.transpose();
        assert!(c[(2, 2)].sqrt() > 4.0 * c[(0, 0)].sqrt().max(c[(1, 1)].sqrt()), "{c}");
    }
}
