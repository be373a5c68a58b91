//! A neighbour's velocity from its measured positions (rendered
//! measurement, where no measurement brings one).

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector3};

/// A neighbour's world velocity from its reconstructed positions: a
/// least-squares quadratic p(τ) = a + bτ + cτ² over the last `window`
/// seconds, τ = t − t_latest, and v = b, the slope at the latest frame.
/// A straight-line fit would be less noisy but report the velocity of the
/// window's middle, half a window late; the quadratic removes that lag for
/// smooth motion (measured on `paper`: containment error 1–2.5 mm with a
/// 0.5 s line, 0.1–0.6 mm with a 0.1 s line), at about four times the
/// noise of a line over the same window.
#[derive(Debug, Clone, Default)]
pub struct VelocityEstimator {
    history: VecDeque<(f64, Vector3<f64>)>,
}

impl VelocityEstimator {
    /// Adds the position `p` measured at `t` and returns the velocity at
    /// `t` (zero until half a window of measurements is in).
    pub fn update(&mut self, t: f64, p: Vector3<f64>, window: f64) -> Vector3<f64> {
        self.history.push_back((t, p));
        while self.history.front().is_some_and(|(t0, _)| t - t0 > window + 1e-9) {
            self.history.pop_front();
        }
        // Until half a window of measurements is in, a slope through a few
        // noisy positions would be mostly noise (two frames 10 ms apart
        // with 10 mm of depth noise: metres per second): no estimate yet.
        let n = self.history.len();
        let (t0, _) = self.history[0];
        let (t_last, p_last) = *self.history.back().expect("just pushed");
        if n < 3 || t_last - t0 < 0.5 * window {
            return Vector3::zeros();
        }
        // Normal equations of the quadratic in τ, per axis (shared matrix).
        let mut a = Matrix3::<f64>::zeros();
        let mut rhs = Matrix3::<f64>::zeros();
        for (ti, pi) in &self.history {
            let tau = ti - t_last;
            let basis = Vector3::new(1.0, tau, tau * tau);
            a += basis * basis.transpose();
            rhs += basis * (pi - p_last).transpose();
        }
        match a.try_inverse() {
            Some(inv) => (inv * rhs).row(1).transpose(),
            None => Vector3::zeros(),
        }
    }

    /// Forgets the history (after a loss, positions before it are stale).
    pub fn reset(&mut self) {
        self.history.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Positions of p(t) = p0 + v t + ½ a t² every 10 ms for `seconds`.
    fn feed(est: &mut VelocityEstimator, seconds: f64, window: f64) -> Vec<(f64, Vector3<f64>)> {
        let (p0, v, acc) = (
            Vector3::new(0.3, -0.1, 0.05),
            Vector3::new(0.02, -0.01, 0.0),
            Vector3::new(0.004, 0.002, 0.0),
        );
        (0..=(seconds * 100.0).round() as usize)
            .map(|k| {
                let t = k as f64 * 0.01;
                let p = p0 + v * t + 0.5 * acc * t * t;
                (t, est.update(t, p, window))
            })
            .collect()
    }

    #[test]
    fn the_slope_of_a_quadratic_motion_is_its_velocity_at_the_latest_frame() {
        let mut est = VelocityEstimator::default();
        let (t, v) = *feed(&mut est, 2.0, 0.5).last().unwrap();
        let exact = Vector3::new(0.02 + 0.004 * t, -0.01 + 0.002 * t, 0.0);
        assert!((v - exact).norm() < 1e-9, "{v} vs {exact}");
    }

    #[test]
    fn there_is_no_estimate_before_half_a_window_of_measurements() {
        let mut est = VelocityEstimator::default();
        let out = feed(&mut est, 0.3, 0.5);
        for (t, v) in &out {
            if *t < 0.25 - 1e-9 {
                assert_eq!(*v, Vector3::zeros(), "an estimate at t = {t}");
            }
        }
        assert!(out.last().unwrap().1.norm() > 0.0);
    }

    #[test]
    fn a_reset_forgets_the_positions_before_it() {
        let mut est = VelocityEstimator::default();
        feed(&mut est, 1.0, 0.5);
        est.reset();
        let v = est.update(5.0, Vector3::new(9.0, 9.0, 9.0), 0.5);
        assert_eq!(v, Vector3::zeros());
    }
}
