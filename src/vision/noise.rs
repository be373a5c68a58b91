//! Sensor noise models that act on measurements (seeded, deterministic).
//! Image-level noise (grey-level Gaussian, shot noise) acts on rendered
//! frames and arrives with the rendered measurement.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::model::stereo::StereoObservation;

/// The `[noise]` table. Default: all off.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseParams {
    /// Std of additive Gaussian noise on rendered images, 8-bit grey levels.
    pub pixel_sigma: f64,
    /// Std of Gaussian jitter on every extracted centroid coordinate, px.
    pub centroid_sigma_px: f64,
    /// Probability that a camera frame of a follower is lost (the
    /// controller keeps what it had).
    pub drop_prob: f64,
    /// Measurements reach the controller this many camera frames late.
    pub latency_frames: u32,
}

/// Adds centroid jitter to one stereo observation: independent N(0, σ²) on
/// the left and right columns, and σ/√2 on the row, which stereo matching
/// takes as the mean of the left and right blob rows.
pub fn jitter_observation<R: Rng + ?Sized>(obs: &StereoObservation, sigma_px: f64, rng: &mut R) -> StereoObservation {
    if sigma_px <= 0.0 {
        return *obs;
    }
    let n = Normal::new(0.0, sigma_px).expect("sigma is finite and positive");
    StereoObservation {
        x1: obs.x1 + n.sample(rng),
        x2: obs.x2 + n.sample(rng),
        y: obs.y + n.sample(rng) / std::f64::consts::SQRT_2,
    }
}
