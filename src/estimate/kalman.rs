//! `kalman`: a Kalman filter of a neighbour's marker in the world frame
//! with a polynomial motion model (Bar-Shalom, Li & Kirubarajan,
//! *Estimation with Applications to Tracking and Navigation*, 2001, §6.2:
//! by default constant velocity, the continuous white-noise acceleration
//! model; `[estimator] motion = "constant_acceleration"` adds the
//! acceleration, driven by white jerk).
//!
//! State x = (p, v), p the marker centre and v its velocity, m and m/s.
//! Between times, ẍ is white noise of spectral density σ_a²
//! (`[estimator] accel_sigma`): over τ, F = [[I, τI], [0, I]] and
//! Q = σ_a² [[τ³/3 I, τ²/2 I], [τ²/2 I, τ I]]. A measurement is the
//! triangulated point with the stereo geometry's own covariance
//! ([`super::position_covariance`]: depth weighted as the disparity says),
//! both linearised about the prediction ([`super::Fix::linearised_at`],
//! free of the triangulation's bias under noise), fused at the time its
//! frame was taken, so a late one (latency) corrects
//! the past and is predicted forward to now. A measurement whose
//! Mahalanobis distance d² = yᵀ S⁻¹ y exceeds the χ²₃ quantile of
//! `gate_probability` is rejected as an outlier (a blob cut by an
//! occluder), unless the last two were too (then the neighbour has
//! manoeuvred). The process noise is scaled up while the innovations are
//! larger than the model says (their average normalised square over its
//! expectation, 3): a constant-velocity model with the small σ_a that
//! filters a steady neighbour's noise would otherwise lag a follower
//! through its first seconds. Unseen, the neighbour is predicted on with growing
//! covariance, and dropped from the target point only once the predicted
//! position's largest standard deviation passes `max_position_sigma_m`;
//! seen again, it is corrected, not restarted, so nothing steps.
//!
//! Latency: the constant-velocity model predicts the position to now but
//! feeds forward the velocity of the capture time, late by the frame's
//! age through every turn of the neighbour; on a path of followers each
//! such error is summed into the others' (`paper` noise-free with
//! `latency_frames` = 5: 0.549 mm against 0.123 mm without latency, the
//! velocity's error at F3 0.13 mm/s against 0.03). So the velocity is
//! carried over the age of the latest frame (not over a loss, which the
//! model predicts as it is) by the acceleration its own fused velocities
//! show, low-passed over [`LATENCY_ACCEL_TIME_S`]: 0.187 mm. Why not the
//! constant-acceleration model: its velocity's response to the motion
//! peaks above 1 and, fed forward between followers that see each
//! other, the loop grows (docs/results.md, *Estimators*).

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::{Estimate, Estimator, Fix, Truth};
use crate::model::kinematics::CameraPose;

/// The motion model's order: what the filter takes to be constant between
/// measurements, but for white noise in the next derivative.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Motion {
    /// Velocity (white acceleration). Default: stable in every case
    /// measured (docs/results.md, *Estimators*).
    #[default]
    ConstantVelocity,
    /// Acceleration (white jerk): follows smooth accelerations without lag
    /// (`paper` noise-free, 62 s: 0.105 mm against 0.122 mm), but its
    /// extrapolation over a latency, of followers that react to each
    /// other, diverges (`paper` with `latency_frames` = 2 or 5 at σ_a = 0.1).
    ConstantAcceleration,
}

impl Motion {
    /// Derivatives in the state per axis (2: p, v; 3: p, v, a).
    fn order(self) -> usize {
        match self {
            Self::ConstantVelocity => 2,
            Self::ConstantAcceleration => 3,
        }
    }
}

/// The filter's settings (`[estimator]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanParams {
    /// The centroid noise σ the follower believes, px: `[estimator]
    /// pixel_sigma_px`, by default `[noise] centroid_sigma_px`, and at least
    /// [`MIN_PIXEL_SIGMA_PX`].
    pub pixel_sigma_px: f64,
    /// The process noise, m/s²: the standard deviation that the model's
    /// last derivative (velocity's rate for constant velocity,
    /// acceleration's for constant acceleration) wanders by over one
    /// second. Default 0.1.
    pub accel_sigma: f64,
    /// The probability a measurement of the modelled noise passes the gate.
    /// Default 0.999.
    pub gate_probability: f64,
    /// The predicted position's standard deviation past which an unseen
    /// neighbour is dropped from the target point, m. Default 0.05.
    pub max_position_sigma_m: f64,
    /// Default constant velocity.
    pub motion: Motion,
}

impl Default for KalmanParams {
    fn default() -> Self {
        Self {
            pixel_sigma_px: MIN_PIXEL_SIGMA_PX,
            accel_sigma: 0.1,
            gate_probability: 0.999,
            max_position_sigma_m: 0.05,
            motion: Motion::default(),
        }
    }
}

/// The least centroid noise a filter assumes, px: the extractor's own
/// error with no jitter is ~0.01 px (docs/results.md), and a filter that
/// believed its measurements exact would follow every rounding.
pub const MIN_PIXEL_SIGMA_PX: f64 = 0.05;

/// The velocity's standard deviation before the second measurement, m/s:
/// faster than any marker of the built-in scenarios moves once the first
/// second's transient is over (the leaders at most 9 mm/s). The
/// acceleration's starts at this per second.
pub const INITIAL_VELOCITY_SIGMA: f64 = 0.1;

/// How fast the innovations' average follows the latest one (its memory
/// is about 1/α measurements).
const NIS_ALPHA: f64 = 0.1;
/// The average NIS above which the model is taken not to fit: twice its
/// expectation (3), which an average over ~10 innovations of a fitting
/// model exceeds with probability ~0.1 %; below it the process noise is
/// the nominal one, so a steady neighbour's filter stays consistent.
const MANOEUVRE_NIS: f64 = 6.0;
/// The most the process noise's variance is scaled up by during a
/// manoeuvre.
const MAX_NOISE_SCALE: f64 = 100.0;
/// Consecutive measurements the gate may reject; the next is taken: a
/// neighbour that keeps turning up elsewhere has manoeuvred, not glitched.
const MAX_REJECTIONS: usize = 2;

/// The time constant of the low-pass on the fused velocities' backward
/// difference that carries the velocity over a frame's age, s. Its gain
/// adds up to τ/T (the age over it) to the velocity's response at high
/// frequency, and the followers of `paper`, which see each other, stand
/// little: noise-free with `latency_frames` = 5, T = 0.2 s grows into an
/// oscillation of metres, 0.3 s gives 0.179 mm RMS over [20, 62] s, 0.4 s
/// 0.188, 0.5 s 0.187, 0.6 s 0.198, 1 s 0.223 (none: 0.549). 0.5 s keeps
/// a margin from the edge.
pub const LATENCY_ACCEL_TIME_S: f64 = 0.5;

/// The `kalman` estimator of one neighbour.
#[derive(Debug, Clone)]
pub struct Kalman {
    params: KalmanParams,
    /// d² above which a measurement is rejected.
    gate: f64,
    /// H: the position out of the state.
    h: DMatrix<f64>,
    /// The state after the latest measurement fused (per axis x, y, z:
    /// position, velocity[, acceleration], axis-major), its covariance and
    /// that measurement's time.
    state: Option<(f64, DVector<f64>, DMatrix<f64>)>,
    /// The innovations' normalised squares (NIS, yᵀ S⁻¹ y), averaged: 3
    /// (their expectation) while the model fits.
    nis: f64,
    /// Measurements the gate rejected, in all and in a row.
    pub rejected: usize,
    in_a_row: usize,
    /// The acceleration the fused velocities' changes show, from the
    /// second fusion on (constant velocity only; see the module's
    /// *Latency*).
    acceleration: Option<Vector3<f64>>,
    /// When the latest frame was taken, seen in it or not: the age a
    /// velocity is carried over is the time since.
    latest_frame: f64,
}

impl Kalman {
    pub fn new(params: KalmanParams) -> Self {
        let gate = ChiSquared::new(3.0)
            .expect("three degrees of freedom")
            .inverse_cdf(params.gate_probability);
        let k = params.motion.order();
        Self {
            params,
            gate,
            h: DMatrix::from_fn(3, 3 * k, |r, c| if c == r * k { 1.0 } else { 0.0 }),
            state: None,
            nis: 3.0,
            rejected: 0,
            in_a_row: 0,
            acceleration: None,
            latest_frame: f64::NEG_INFINITY,
        }
    }

    /// The process noise's intensity now: `accel_sigma`, scaled up while
    /// the innovations are larger than the model says (a manoeuvre: a
    /// follower's start, a leader's turn) by their average NIS over
    /// [`MANOEUVRE_NIS`] (Bar-Shalom, Li & Kirubarajan 2001, §11.2.2,
    /// continuous noise level adjustment).
    fn noise_sigma(&self) -> f64 {
        self.params.accel_sigma * (self.nis / MANOEUVRE_NIS).clamp(1.0, MAX_NOISE_SCALE).sqrt()
    }

    /// The state and covariance at `t` (≥ the state's time), predicted.
    fn predicted(&self, t: f64) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let (t0, x, p) = self.state.as_ref()?;
        let (f, q) = transition(self.params.motion.order(), t - t0, self.noise_sigma());
        Some((&f * x, &f * p * f.transpose() + q))
    }

    /// The velocity of a state.
    fn velocity_of(&self, x: &DVector<f64>) -> Vector3<f64> {
        let k = self.params.motion.order();
        Vector3::from_fn(|a, _| x[a * k + 1])
    }

    /// (position, velocity) and their 6 × 6 covariance from a state.
    fn position_velocity(&self, x: &DVector<f64>, p: &DMatrix<f64>) -> (Vector3<f64>, Vector3<f64>, Matrix6<f64>) {
        let k = self.params.motion.order();
        // Index of derivative d of axis a.
        let at = |i: usize| (i % 3) * k + i / 3;
        let position = Vector3::from_fn(|a, _| x[at(a)]);
        let velocity = Vector3::from_fn(|a, _| x[at(3 + a)]);
        let cov = Matrix6::from_fn(|r, c| p[(at(r), at(c))]);
        (position, velocity, cov)
    }
}

/// F and Q of the polynomial model of `order` derivatives per axis over τ
/// seconds (τ ≥ 0), with white noise of intensity σ² in the next
/// derivative (Bar-Shalom et al. 2001, §6.2.2 and §6.2.3): F[i][j] =
/// τ^(j−i)/(j−i)!, Q[i][j] = σ² τ^(2k−1−i−j) / ((2k−1−i−j) (k−1−i)! (k−1−j)!).
fn transition(order: usize, tau: f64, sigma: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let tau = tau.max(0.0);
    let fact = |n: usize| (1..=n).product::<usize>() as f64;
    let k = order;
    let block_f = DMatrix::from_fn(k, k, |i, j| {
        if j >= i {
            tau.powi((j - i) as i32) / fact(j - i)
        } else {
            0.0
        }
    });
    let q = sigma * sigma;
    let block_q = DMatrix::from_fn(k, k, |i, j| {
        let n = 2 * k - 1 - i - j;
        q * tau.powi(n as i32) / (n as f64 * fact(k - 1 - i) * fact(k - 1 - j))
    });
    let mut f = DMatrix::zeros(3 * k, 3 * k);
    let mut big_q = DMatrix::zeros(3 * k, 3 * k);
    for a in 0..3 {
        f.view_mut((a * k, a * k), (k, k)).copy_from(&block_f);
        big_q.view_mut((a * k, a * k), (k, k)).copy_from(&block_q);
    }
    (f, big_q)
}

/// The acceleration tracked from fused velocities: `previous`, then the
/// velocity changed by `dv` over `dt` since the fusion before, its
/// backward difference low-passed over [`LATENCY_ACCEL_TIME_S`] (zero at
/// the first difference).
fn accelerated(previous: Option<Vector3<f64>>, dt: f64, dv: Vector3<f64>) -> Vector3<f64> {
    match previous {
        Some(a) if dt > 0.0 => a + (dv / dt - a) * (dt / (LATENCY_ACCEL_TIME_S + dt)),
        Some(a) => a,
        None => Vector3::zeros(),
    }
}

/// The largest eigenvalue of a symmetric 3 × 3 matrix.
fn largest_eigenvalue(m: &Matrix3<f64>) -> f64 {
    m.symmetric_eigenvalues().max()
}

impl Estimator for Kalman {
    fn name(&self) -> &str {
        "kalman"
    }

    fn measured(&mut self, fix: &Fix, _truth: Option<&Truth>) {
        self.latest_frame = self.latest_frame.max(fix.t);
        let k = self.params.motion.order();
        let prediction = self.predicted(fix.t);
        // Linearised about the prediction where there is one
        // (`Fix::linearised_at`: unbiased, where the triangulated point and
        // its own covariance are not); the first measurement as triangulated.
        let (z, covariance) = match prediction
            .as_ref()
            .and_then(|(x, _)| fix.linearised_at(&Vector3::new(x[0], x[k], x[2 * k])))
        {
            Some((z, c)) => (z, Some(c)),
            None => (fix.position, fix.covariance()),
        };
        let Some(covariance) = covariance else {
            // A point at infinity (zero disparity) says nothing of where
            // the neighbour is.
            self.rejected += 1;
            return;
        };
        let r = DMatrix::from_fn(3, 3, |i, j| covariance[(i, j)]);
        let h = &self.h;
        let Some((x, p)) = prediction else {
            let mut x = DVector::zeros(3 * k);
            let mut p = DMatrix::zeros(3 * k, 3 * k);
            for a in 0..3 {
                x[a * k] = fix.position[a];
                for b in 0..3 {
                    p[(a * k, b * k)] = covariance[(a, b)];
                }
                for d in 1..k {
                    p[(a * k + d, a * k + d)] = INITIAL_VELOCITY_SIGMA.powi(2);
                }
            }
            self.state = Some((fix.t, x, p));
            return;
        };
        let z = DVector::from_column_slice(z.as_slice());
        let y = z - h * &x;
        let s = h * &p * h.transpose() + &r;
        let Some(s_inv) = s.try_inverse() else {
            self.rejected += 1;
            return;
        };
        let nis = (y.transpose() * &s_inv * &y)[0];
        // Every innovation, gated or not, tells whether the model fits.
        self.nis += NIS_ALPHA * (nis - self.nis);
        if nis > self.gate && self.in_a_row < MAX_REJECTIONS {
            // The prediction stands; its time stays the last fused one.
            self.rejected += 1;
            self.in_a_row += 1;
            return;
        }
        self.in_a_row = 0;
        let gain = &p * h.transpose() * s_inv;
        let i_kh = DMatrix::identity(3 * k, 3 * k) - &gain * h;
        // Joseph's form keeps P symmetric and positive definite.
        let p = &i_kh * &p * i_kh.transpose() + &gain * r * gain.transpose();
        let x = x + gain * y;
        if self.params.motion == Motion::ConstantVelocity {
            let (t0, x0, _) = self.state.as_ref().expect("a prediction comes from a state");
            let dv = self.velocity_of(&x) - self.velocity_of(x0);
            self.acceleration = Some(accelerated(self.acceleration, fix.t - t0, dv));
        }
        self.state = Some((fix.t, x, p));
    }

    fn missed(&mut self, t: f64) {
        self.latest_frame = self.latest_frame.max(t);
    }

    fn estimate(&mut self, t: f64, pose: &CameraPose) -> Option<Estimate> {
        let (x, p) = self.predicted(t)?;
        let (mut position, mut velocity, covariance) = self.position_velocity(&x, &p);
        let age = t - self.latest_frame;
        if let Some(a) = self.acceleration.filter(|_| age > 0.0) {
            velocity += a * age;
            position += a * (0.5 * age * age);
        }
        Some(Estimate::in_frame(pose, position, velocity, Some(covariance)))
    }

    fn expired(&self, _since: f64, t: f64) -> Option<bool> {
        let (x, p) = self.predicted(t)?;
        let (_, _, cov) = self.position_velocity(&x, &p);
        let position = cov.fixed_view::<3, 3>(0, 0).into_owned();
        Some(largest_eigenvalue(&position).sqrt() > self.params.max_position_sigma_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::stereo::{StereoParams, observe_point};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    const STEREO: StereoParams = StereoParams {
        focal_px: 400.0,
        baseline: 0.06,
    };

    fn pose() -> CameraPose {
        // Looking along world −x from (0.8, 0.3, 0.12): the camera's z axis
        // is world −x, its x axis world +z (as on the arms).
        CameraPose {
            origin: Vector3::new(0.8, 0.3, 0.12),
            cam_from_world: Matrix3::new(0.0, 0.0, 1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 0.0),
        }
    }

    /// A neighbour at p0 + v t seen every 10 ms with `sigma` px of jitter.
    fn fixes(seconds: f64, sigma: f64, seed: u64) -> Vec<(Fix, Truth)> {
        let (p0, v) = (Vector3::new(0.4, 0.28, 0.03), Vector3::new(0.006, -0.008, 0.0));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = Normal::new(0.0, sigma).unwrap();
        let pose = pose();
        (0..(seconds * 100.0) as usize)
            .map(|k| {
                let t = k as f64 * 0.01;
                let p = p0 + v * t;
                let o = observe_point(&STEREO, &pose.to_camera(&p));
                let jittered = crate::model::stereo::StereoObservation {
                    x1: o.x1 + n.sample(&mut rng),
                    x2: o.x2 + n.sample(&mut rng),
                    y: o.y + n.sample(&mut rng) / std::f64::consts::SQRT_2,
                };
                (
                    Fix::new(t, jittered, &STEREO, &pose, sigma),
                    Truth {
                        position: p,
                        velocity: v,
                    },
                )
            })
            .collect()
    }

    #[test]
    fn a_still_filter_follows_a_constant_velocity_and_gates_almost_nothing() {
        // The model is the motion (σ_a → 0). Its consistency over many
        // runs, against the window: tests/core/estimators.rs.
        let mut rejected = 0;
        for seed in 0..10 {
            let mut kf = Kalman::new(KalmanParams {
                pixel_sigma_px: 1.0,
                accel_sigma: 1e-5,
                ..KalmanParams::default()
            });
            let mut last_err = 0.0;
            for (fix, truth) in fixes(10.0, 1.0, 20 + seed) {
                kf.measured(&fix, None);
                let est = kf.estimate(fix.t, &fix.pose).unwrap();
                if fix.t < 5.0 {
                    continue;
                }
                last_err = (est.velocity_world - truth.velocity).norm();
            }
            assert!(last_err < 0.002, "{last_err}");
            rejected += kf.rejected;
        }
        // 0.1 % of 10 000 lie outside the gate's 99.9 %.
        assert!(rejected <= 25, "{rejected} rejected of 10000");
    }

    #[test]
    fn an_unseen_neighbour_is_predicted_with_growing_covariance_until_it_expires() {
        let mut kf = Kalman::new(KalmanParams {
            pixel_sigma_px: 1.0,
            ..KalmanParams::default()
        });
        let all = fixes(10.0, 1.0, 2);
        for (fix, _) in &all[..500] {
            kf.measured(fix, None);
        }
        let (t5, pose) = (all[499].0.t, all[499].0.pose);
        let sigma_at = |kf: &mut Kalman, t: f64| {
            let p = kf.estimate(t, &pose).unwrap().covariance.unwrap();
            largest_eigenvalue(&p.fixed_view::<3, 3>(0, 0).into_owned()).sqrt()
        };
        let (s1, s2) = (sigma_at(&mut kf, t5 + 0.5), sigma_at(&mut kf, t5 + 2.0));
        assert!(s2 > s1, "{s1} {s2}");
        assert_eq!(kf.expired(t5, t5 + 0.5), Some(false));
        let far = (1..)
            .map(|k| t5 + k as f64)
            .find(|&t| kf.expired(t5, t) == Some(true))
            .unwrap();
        assert!(sigma_at(&mut kf, far) > 0.05);
        // A wild measurement is gated out.
        // 60 px to the side: 6 cm at 0.4 m.
        let (t, mut obs) = (all[500].0.t, all[500].0.observation);
        obs.x1 += 60.0;
        obs.x2 += 60.0;
        let wild = Fix::new(t, obs, &STEREO, &pose, 1.0);
        let before = kf.rejected;
        kf.measured(&wild, None);
        assert_eq!(kf.rejected, before + 1);
    }

    #[test]
    fn a_still_neighbour_is_estimated_without_the_triangulations_bias() {
        // At 3 px the triangulated depth is biased by Z·2σ²/σ_d² ≈ 2 mm
        // (σ_d ≈ 60 px of disparity at 0.4 m); a filter that averages the
        // triangulated points inherits it, one linearised at its
        // prediction does not. Four neighbours' minute-long stays.
        let pose = pose();
        let point = Vector3::new(0.02, -0.01, 0.4);
        let world = pose.to_world(&point);
        let o = observe_point(&STEREO, &point);
        let (mut raw, mut filtered) = (0.0, 0.0);
        let seeds = 4;
        for seed in 0..seeds {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10 + seed);
            let n = Normal::new(0.0, 3.0).unwrap();
            let mut kf = Kalman::new(KalmanParams {
                pixel_sigma_px: 3.0,
                accel_sigma: 1e-6,
                ..KalmanParams::default()
            });
            let count = 6000;
            for k in 0..count {
                let jittered = crate::model::stereo::StereoObservation {
                    x1: o.x1 + n.sample(&mut rng),
                    x2: o.x2 + n.sample(&mut rng),
                    y: o.y + n.sample(&mut rng) / std::f64::consts::SQRT_2,
                };
                let fix = Fix::new(k as f64 * 0.01, jittered, &STEREO, &pose, 3.0);
                raw += (fix.point[2] - point[2]) / (count * seeds) as f64;
                kf.measured(&fix, None);
            }
            let est = kf.estimate(60.0, &pose).unwrap();
            filtered += (pose.to_camera(&est.position_world)[2] - point[2]) / seeds as f64;
            assert!((est.position_world - world).norm() < 0.003);
        }
        assert!(raw > 1.5e-3, "the triangulated depth's bias {raw}");
        assert!(filtered.abs() < 0.5e-3, "the filter's depth bias {filtered}");
    }
}
