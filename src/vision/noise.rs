//! Sensor noise models (seeded, deterministic): centroid jitter on a
//! stereo observation, and read and shot noise on 8-bit images. Their
//! settings are the scenario's `[noise]` table
//! (`scenario::NoiseParams`).

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::model::stereo::StereoObservation;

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

/// Image noise on 8-bit RGBA buffers: Poisson shot noise (Gaussian
/// approximation, exact enough from ~20 electrons a pixel up) and additive
/// Gaussian read noise, both rounded and clamped to 0..=255; alpha is left
/// alone. Standard normal variates come from a 65 536-entry inverse-CDF
/// table indexed by 16 random bits: exact quantiles at (k + ½)/65 536, tails
/// cut at ±4.3σ (probability 1.7e-5), about a nanosecond a channel.
pub struct ImageNoise {
    table: Vec<f32>,
    /// The table scaled by σ in 1/256 grey levels, for the σ last used:
    /// additive noise alone runs in integer arithmetic.
    scaled: Vec<i32>,
    scaled_sigma: f64,
}

impl Default for ImageNoise {
    fn default() -> Self {
        Self::new()
    }
}

impl ImageNoise {
    pub fn new() -> Self {
        let table = (0..65536)
            .map(|k| inverse_normal_cdf((k as f64 + 0.5) / 65536.0) as f32)
            .collect();
        Self {
            table,
            scaled: Vec::new(),
            scaled_sigma: f64::NAN,
        }
    }

    /// Adds shot noise for `full_well` electrons at level 255 (0: none) and
    /// read noise of `sigma` grey levels.
    pub fn apply<R: Rng + ?Sized>(&mut self, rgba: &mut [u8], sigma: f64, full_well: f64, rng: &mut R) {
        if full_well <= 0.0 {
            self.apply_additive(rgba, sigma, rng);
            return;
        }
        let sigma = sigma as f32;
        let shot_gain = (255.0 / full_well) as f32;
        let table = &self.table;
        let mut bits = 0u64;
        let mut left = 0;
        let mut normal = || {
            if left == 0 {
                bits = rng.next_u64();
                left = 4;
            }
            left -= 1;
            let z = table[(bits & 0xffff) as usize];
            bits >>= 16;
            z
        };
        for px in rgba.chunks_exact_mut(4) {
            for c in &mut px[..3] {
                let v = *c as f32;
                let mut out = v + normal() * (v * shot_gain).sqrt();
                if sigma > 0.0 {
                    out += normal() * sigma;
                }
                *c = out.round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    fn apply_additive<R: Rng + ?Sized>(&mut self, rgba: &mut [u8], sigma: f64, rng: &mut R) {
        if sigma <= 0.0 {
            return;
        }
        if self.scaled_sigma != sigma {
            self.scaled = self
                .table
                .iter()
                .map(|&z| (z as f64 * sigma * 256.0).round() as i32)
                .collect();
            self.scaled_sigma = sigma;
        }
        let table = &self.scaled;
        for chunk in rgba.chunks_exact_mut(16) {
            // Four pixels, twelve channels: three 64-bit draws.
            let words = [rng.next_u64(), rng.next_u64(), rng.next_u64()];
            for (k, px) in chunk.chunks_exact_mut(4).enumerate() {
                for (ch, c) in px[..3].iter_mut().enumerate() {
                    let j = 3 * k + ch;
                    let idx = ((words[j / 4] >> (16 * (j % 4))) & 0xffff) as usize;
                    let out = ((*c as i32) << 8) + table[idx] + 128;
                    *c = (out >> 8).clamp(0, 255) as u8;
                }
            }
        }
        // A tail of fewer than four pixels.
        let tail = rgba.len() / 16 * 16;
        for px in rgba[tail..].chunks_exact_mut(4) {
            let w = rng.next_u64();
            for (ch, c) in px[..3].iter_mut().enumerate() {
                let out = ((*c as i32) << 8) + table[((w >> (16 * ch)) & 0xffff) as usize] + 128;
                *c = (out >> 8).clamp(0, 255) as u8;
            }
        }
    }
}

/// Φ⁻¹(p) by Acklam's rational approximation (relative error below
/// 1.2e-9 on (0, 1)).
#[allow(clippy::excessive_precision)] // the published coefficients, as printed
pub fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p_low = 0.02425;
    if p < p_low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - p_low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    }
}
