//! Sensor noise models (seeded, deterministic): centroid jitter on each
//! view's blob, and read and shot noise on 8-bit images. Their settings
//! are the scenario's `[noise]` table (`scenario::NoiseParams`).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::stereo::StereoObservation;

/// Centroid jitter: independent N(0, σ²) on each view's blob centre (u, v),
/// added where a real sensor's error is, before stereo matching, so that
/// the row check and the area test see it. σ is `sigma_px` for a blob of
/// `reference_area_px`, and with an area model σ √(A_ref / A) for a blob
/// of area A: the centroid of N pixels each with independent noise
/// scatters as 1/√N, so a marker twice as far (a quarter of the area)
/// jitters twice as much.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentroidJitter {
    /// σ at the reference area, px.
    pub sigma_px: f64,
    /// The area σ is stated at, px²; `None`: σ whatever the area.
    pub reference_area_px: Option<f64>,
}

/// The jitter one view's blob received, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewJitter {
    pub du: f64,
    pub dv: f64,
    /// The σ it was drawn with.
    pub sigma_px: f64,
}

impl CentroidJitter {
    pub fn is_on(&self) -> bool {
        self.sigma_px > 0.0
    }

    /// σ for a blob of `area_px` (px²). Areas under one pixel count as one.
    pub fn sigma_at(&self, area_px: f64) -> f64 {
        match self.reference_area_px {
            None => self.sigma_px,
            Some(reference) => self.sigma_px * (reference / area_px.max(1.0)).sqrt(),
        }
    }

    /// The jitter of a left and a right blob of areas `areas` (px²): two
    /// normals a view, (u, v), left first. Both modes draw them in this
    /// order, so a seed gives analytic and rendered runs the same noise.
    pub fn draw<R: Rng + ?Sized>(&self, areas: [f64; 2], rng: &mut R) -> [ViewJitter; 2] {
        areas.map(|area| {
            let sigma_px = self.sigma_at(area);
            let du: f64 = StandardNormal.sample(rng);
            let dv: f64 = StandardNormal.sample(rng);
            ViewJitter {
                du: sigma_px * du,
                dv: sigma_px * dv,
                sigma_px,
            }
        })
    }
}

/// `obs` with the views' jitter added: x1 and x2 take their view's column
/// error, y (the mean of the two rows) the mean of the row errors.
pub fn jittered(obs: &StereoObservation, jitter: &[ViewJitter; 2]) -> StereoObservation {
    StereoObservation {
        x1: obs.x1 + jitter[0].du,
        x2: obs.x2 + jitter[1].du,
        y: obs.y + 0.5 * (jitter[0].dv + jitter[1].dv),
    }
}

/// Which image a pixel's noise belongs to. Image noise is counter-based:
/// the noise of a pixel is a function of (seed, frame, view, pixel) alone,
/// never of which other pixels were noised before it, so a window of a
/// frame gets exactly the noise the same pixels get in the full frame
/// (what region-of-interest rendering needs to measure the same blobs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoiseKey {
    pub seed: u64,
    /// The camera frame, counted from 0.
    pub frame: u64,
    /// The view within the frame (follower × left/right).
    pub view: u64,
}

/// Where a buffer lies in its image: rows of `width` pixels starting at
/// column `x0`, row `y0` of an image `image_width` pixels wide.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub x0: u32,
    pub y0: u32,
    pub width: u32,
    pub image_width: u32,
}

impl Window {
    /// The rectangle `rect` of an image `image_width` pixels wide.
    pub fn of(rect: crate::vision::image::Rect, image_width: u32) -> Self {
        Self {
            x0: rect.x,
            y0: rect.y,
            width: rect.width,
            image_width,
        }
    }

    /// A whole image `width` pixels wide.
    pub fn full(width: u32) -> Self {
        Self {
            x0: 0,
            y0: 0,
            width,
            image_width: width,
        }
    }
}

/// SplitMix64's finaliser (Steele, Lea & Flood, "Fast splittable
/// pseudorandom number generators", OOPSLA 2014): a bijection of 64-bit
/// words whose outputs for consecutive inputs pass BigCrush, which makes it
/// a counter-based generator.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl NoiseKey {
    /// The stream of this image.
    fn stream(&self) -> u64 {
        splitmix64(splitmix64(splitmix64(self.seed ^ 0x6e6f_6973_655f_696d) ^ self.frame) ^ self.view)
    }
}

/// 64 random bits, number `draw` (0 or 1) of pixel `index` of the image
/// whose stream is `stream`.
fn pixel_word(stream: u64, index: u64, draw: u64) -> u64 {
    splitmix64(stream ^ (index << 1 | draw))
}

/// Image noise on 8-bit RGBA buffers: Poisson shot noise (Gaussian
/// approximation, exact enough from ~20 electrons a pixel up) and additive
/// Gaussian read noise, both rounded and clamped to 0..=255; alpha is left
/// alone. Standard normal variates come from a 65 536-entry inverse-CDF
/// table indexed by 16 random bits: exact quantiles at (k + ½)/65 536, tails
/// cut at ±4.3σ (probability 1.7e-5). The bits are counter-based
/// ([`NoiseKey`]): one 64-bit word per pixel for read noise alone (16 bits
/// a channel), two with shot noise.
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
    /// read noise of `sigma` grey levels to `rgba`, the pixels of `window`
    /// of the image `key` names.
    pub fn apply(&mut self, rgba: &mut [u8], window: Window, sigma: f64, full_well: f64, key: NoiseKey) {
        if full_well <= 0.0 {
            self.apply_additive(rgba, window, sigma, key);
            return;
        }
        let stream = key.stream();
        let sigma = sigma as f32;
        let shot_gain = (255.0 / full_well) as f32;
        let table = &self.table;
        let z = |w: u64, k: u64| table[((w >> (16 * k)) & 0xffff) as usize];
        for (row, line) in rgba.chunks_mut(4 * window.width as usize).enumerate() {
            let first = (window.y0 as u64 + row as u64) * window.image_width as u64 + window.x0 as u64;
            for (col, px) in line.chunks_exact_mut(4).enumerate() {
                let index = first + col as u64;
                let (w0, w1) = (pixel_word(stream, index, 0), pixel_word(stream, index, 1));
                // Shot normals from w0's words 0..3, read normals from w0's
                // fourth and w1's first two.
                let read = [z(w0, 3), z(w1, 0), z(w1, 1)];
                for (c, v) in px[..3].iter_mut().enumerate() {
                    let level = *v as f32;
                    let mut out = level + z(w0, c as u64) * (level * shot_gain).sqrt();
                    if sigma > 0.0 {
                        out += read[c] * sigma;
                    }
                    *v = out.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }

    fn apply_additive(&mut self, rgba: &mut [u8], window: Window, sigma: f64, key: NoiseKey) {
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
        let stream = key.stream();
        let table = &self.scaled;
        for (row, line) in rgba.chunks_mut(4 * window.width as usize).enumerate() {
            let first = (window.y0 as u64 + row as u64) * window.image_width as u64 + window.x0 as u64;
            for (col, px) in line.chunks_exact_mut(4).enumerate() {
                let w = pixel_word(stream, first + col as u64, 0);
                for (c, v) in px[..3].iter_mut().enumerate() {
                    let out = ((*v as i32) << 8) + table[((w >> (16 * c)) & 0xffff) as usize] + 128;
                    *v = (out >> 8).clamp(0, 255) as u8;
                }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A gradient image, so every pixel's noise lands on its own value.
    fn image(width: u32, height: u32) -> Vec<u8> {
        (0..width * height)
            .flat_map(|i| {
                let v = (i % 251) as u8;
                [v, v.wrapping_add(3), v.wrapping_add(7), 200]
            })
            .collect()
    }

    /// The pixels of `window` (x0, y0, w, h) cut from a `width`-wide image.
    fn cut(img: &[u8], width: u32, (x0, y0, w, h): (u32, u32, u32, u32)) -> Vec<u8> {
        (y0..y0 + h)
            .flat_map(|y| {
                let start = 4 * (y * width + x0) as usize;
                img[start..start + 4 * w as usize].to_vec()
            })
            .collect()
    }

    #[test]
    fn a_window_gets_the_noise_of_the_same_pixels_in_the_full_frame() {
        let (width, height) = (97, 61);
        let key = NoiseKey {
            seed: 7,
            frame: 12,
            view: 3,
        };
        let mut noise = ImageNoise::new();
        for (sigma, full_well) in [(4.0, 0.0), (2.0, 3000.0), (0.0, 3000.0)] {
            let mut full = image(width, height);
            noise.apply(&mut full, Window::full(width), sigma, full_well, key);
            assert_ne!(full, image(width, height), "σ {sigma}, full well {full_well}: no noise");
            for rect in [(0, 0, 97, 1), (10, 5, 13, 9), (96, 60, 1, 1), (40, 20, 57, 41)] {
                let clean = image(width, height);
                let mut window = cut(&clean, width, rect);
                let w = Window {
                    x0: rect.0,
                    y0: rect.1,
                    width: rect.2,
                    image_width: width,
                };
                noise.apply(&mut window, w, sigma, full_well, key);
                assert_eq!(
                    window,
                    cut(&full, width, rect),
                    "σ {sigma}, full well {full_well}, window {rect:?}"
                );
            }
        }
    }

    #[test]
    fn every_frame_and_view_has_noise_of_its_own() {
        let width = 64;
        let mut noise = ImageNoise::new();
        let noised = |noise: &mut ImageNoise, key: NoiseKey| {
            let mut img = vec![128u8; 4 * 64 * 64];
            noise.apply(&mut img, Window::full(width), 3.0, 0.0, key);
            img
        };
        let key = NoiseKey {
            seed: 1,
            frame: 0,
            view: 0,
        };
        let base = noised(&mut noise, key);
        assert_eq!(noised(&mut noise, key), base, "the same key, the same noise");
        for other in [
            NoiseKey { seed: 2, ..key },
            NoiseKey { frame: 1, ..key },
            NoiseKey { view: 1, ..key },
        ] {
            let img = noised(&mut noise, other);
            let same = img.iter().zip(&base).filter(|(a, b)| a == b).count();
            // Independent N(0, 3²) rounded: equal in about 13 % of channels
            // (and every alpha).
            assert!(same < base.len() / 3, "{other:?}: {same} of {} bytes equal", base.len());
        }
    }
}
