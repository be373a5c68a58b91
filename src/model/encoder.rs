//! Joint encoders: what a follower's controller knows of its own joints
//! (`[plant] encoder_counts_per_rev`, `[plant] encoder_noise_rad`).
//!
//! An incremental encoder of N counts per revolution reads the angle to
//! its nearest count (a mid-tread quantiser of step 2π/N), after an
//! additive Gaussian angle noise (read-out noise, eccentricity) of std
//! `noise_rad`. The joint rate is not measured: it is the readings'
//! backward difference, low-passed over [`RATE_FILTER_S`] — the "finite
//! difference with a first-order filter" of Brown, Schneider & Mulligan,
//! "Analysis of algorithms for velocity estimation from discrete position
//! versus time data", IEEE Trans. Industrial Electronics 39(1), 1992. A
//! raw difference of a 4096-count encoder at 1 kHz moves in steps of
//! 2π/4096/1 ms = 1.53 rad/s, hundreds of times the followers' rates once
//! they track.

use std::f64::consts::TAU;

/// The encoders of every follower's joints. `Default`: exact (no
/// quantisation, no noise), the joints' true state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EncoderParams {
    /// Counts per revolution N: the angle is read to the nearest 2π/N.
    /// Default none (exact).
    pub counts_per_rev: Option<u32>,
    /// Std of the additive noise on the angle before quantisation, rad.
    /// Default 0.
    pub noise_rad: f64,
}

impl EncoderParams {
    /// Whether the controller gets the joints' true state.
    pub fn exact(&self) -> bool {
        self.counts_per_rev.is_none() && self.noise_rad == 0.0
    }
}

/// The time constant of the low-pass on the readings' backward
/// difference that gives the joint rate, s. The damping K_v s acts on
/// this rate, so its lag enters the loop: on `paper` (analytic, 62 s,
/// 4096 counts, judged over [20, 62] s) 2 ms gives 0.561 mm with the
/// torque varying by 49.6 kN·m/s, 5 ms 0.446 mm and 13.7 kN·m/s, 10 ms
/// 0.974 mm, and 20 ms diverges (exact encoders: 0.133 mm, 29 N·m/s).
pub const RATE_FILTER_S: f64 = 0.005;

/// The reading of angle `q` (rad) with the noise sample `noise` (rad).
pub fn read_angle(params: &EncoderParams, q: f64, noise: f64) -> f64 {
    let q = q + noise;
    match params.counts_per_rev {
        Some(n) => {
            let step = TAU / f64::from(n);
            (q / step).round() * step
        }
        None => q,
    }
}

/// The rate estimate after a reading: `rate` (the previous estimate)
/// moved towards the backward difference of the readings over `dt` by
/// dt/(T + dt), T = [`RATE_FILTER_S`] (a first-order low-pass, discretised
/// by backward Euler; its gain at DC is 1, so a steady rate is read
/// exactly on average).
pub fn filtered_rate(rate: f64, previous_reading: f64, reading: f64, dt: f64) -> f64 {
    let raw = (reading - previous_reading) / dt;
    rate + (raw - rate) * (dt / (RATE_FILTER_S + dt))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reading_is_the_nearest_count_and_exact_without_counts() {
        let p = EncoderParams {
            counts_per_rev: Some(4096),
            noise_rad: 0.0,
        };
        let step = TAU / 4096.0;
        for q in [0.0, 0.3, -2.1, 1.0 + 0.49 * step, 1.0 - 0.49 * step] {
            let r = read_angle(&p, q, 0.0);
            assert!((r / step - (r / step).round()).abs() < 1e-9, "{r} is not on a count");
            assert!((r - q).abs() <= 0.5 * step + 1e-15, "{q} read as {r}");
        }
        assert_eq!(read_angle(&EncoderParams::default(), 0.3, 0.0), 0.3);
        assert!(EncoderParams::default().exact());
    }

    #[test]
    fn the_rate_of_a_steady_ramp_converges_to_its_slope_through_the_quantiser() {
        let p = EncoderParams {
            counts_per_rev: Some(4096),
            noise_rad: 0.0,
        };
        let (dt, slope) = (0.001, 0.05);
        let (mut rate, mut last) = (0.0, read_angle(&p, 0.0, 0.0));
        let mut late = Vec::new();
        for k in 1..=2000 {
            let r = read_angle(&p, slope * k as f64 * dt, 0.0);
            rate = filtered_rate(rate, last, r, dt);
            last = r;
            if k > 1000 {
                late.push(rate);
            }
        }
        let mean = late.iter().sum::<f64>() / late.len() as f64;
        assert!((mean - slope).abs() < 0.01 * slope, "mean rate {mean} against {slope}");
    }
}
