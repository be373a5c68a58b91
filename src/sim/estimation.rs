//! How well a follower estimated its neighbours: the RMS velocity error
//! and the NEES consistency of its estimates against the truth, at every
//! camera frame it had one (where the scenario names an estimator).
//!
//! NEES is eᵀ P⁻¹ e for e = (p̂ − p, v̂ − v) and the estimator's covariance
//! P (Bar-Shalom, Li & Kirubarajan 2001, §5.4.2): for a consistent filter
//! it is χ² with 6 degrees of freedom, inside [χ²₆(0.025), χ²₆(0.975)] =
//! [1.24, 14.45] at 95 % of the frames.

use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::report::{EstimateSample, EstimationReport};

#[derive(Debug, Clone)]
pub(super) struct EstimationStats {
    velocity_error2: f64,
    estimates: usize,
    nees_inside: usize,
    with_covariance: usize,
    bounds: [f64; 2],
}

impl Default for EstimationStats {
    fn default() -> Self {
        let chi2 = ChiSquared::new(6.0).expect("six degrees of freedom");
        Self {
            velocity_error2: 0.0,
            estimates: 0,
            nees_inside: 0,
            with_covariance: 0,
            bounds: [chi2.inverse_cdf(0.025), chi2.inverse_cdf(0.975)],
        }
    }
}

/// The NEES of one estimate (NaN without a covariance or an invertible
/// one).
pub fn nees(s: &EstimateSample) -> f64 {
    crate::estimate::nees(
        &s.position,
        &s.velocity,
        s.covariance.as_ref(),
        &s.true_position,
        &s.true_velocity,
    )
}

impl EstimationStats {
    /// A camera frame's estimates.
    pub fn record(&mut self, samples: &[EstimateSample]) {
        for s in samples.iter().filter(|s| s.velocity.iter().all(|v| v.is_finite())) {
            self.velocity_error2 += (s.velocity - s.true_velocity).norm_squared();
            self.estimates += 1;
            let n = nees(s);
            if n.is_finite() {
                self.with_covariance += 1;
                self.nees_inside += usize::from((self.bounds[0]..=self.bounds[1]).contains(&n));
            }
        }
    }

    pub fn result(&self, estimator: &str) -> EstimationReport {
        EstimationReport {
            estimator: estimator.to_string(),
            velocity_error_rms_mps: (self.estimates > 0).then(|| (self.velocity_error2 / self.estimates as f64).sqrt()),
            nees_in_bounds: (self.with_covariance > 0).then(|| self.nees_inside as f64 / self.with_covariance as f64),
        }
    }
}
