//! `window`: a neighbour's velocity from its measured positions, the slope
//! of a least-squares quadratic over the last `velocity_window_s` seconds
//! (the default estimator, in analytic and rendered runs alike). The
//! point it reports is the latest measurement as taken, held while the
//! neighbour is lost, with velocity zero: a held position stands still.

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector3};

use super::{Estimate, Estimator, Fix, Truth};
use crate::model::kinematics::CameraPose;

/// The `window` estimator of one neighbour.
#[derive(Debug, Clone)]
pub struct Window {
    window_s: f64,
    velocity: VelocityEstimator,
    /// The latest measurement's estimate (velocity zero while lost).
    held: Option<Estimate>,
}

impl Window {
    /// A quadratic over `window_s` seconds.
    pub fn new(window_s: f64) -> Self {
        Self {
            window_s,
            velocity: VelocityEstimator::default(),
            held: None,
        }
    }
}

impl Estimator for Window {
    fn name(&self) -> &str {
        "window"
    }

    fn measured(&mut self, fix: &Fix, _truth: Option<&Truth>) {
        let v = self.velocity.update(fix.t, fix.position, self.window_s);
        self.held = Some(Estimate::held(fix, v));
    }

    fn missed(&mut self, _t: f64) {
        // The held position stands still, so its velocity is zero: a stale
        // velocity fed forward (12) while the position is frozen pushes the
        // follower away from the target for the whole hold (rendered
        // `large`, where L5 hides F14 from F13 and F15 for up to 1.5 s at a
        // time; with a 0.2 s window 529 mm at 20 s with the stale
        // velocity, 17 mm without). The history before a loss is stale.
        self.velocity.reset();
        if let Some(held) = &mut self.held {
            held.standing_still();
        }
    }

    fn estimate(&mut self, _t: f64, _pose: &CameraPose) -> Option<Estimate> {
        self.held
    }
}

/// A neighbour's world velocity from its reconstructed positions: a
/// least-squares quadratic p(τ) = a + bτ + cτ² over the last `window`
/// seconds, τ = t − t_latest, and v = b, the slope at the latest frame.
///
/// A straight-line fit would be less noisy but report the velocity of the
/// window's middle, half a window late; the quadratic removes that lag for
/// smooth motion (`paper`, analytic, 20 s: worst containment error 0.67 mm
/// with a 0.2 s quadratic, 1.27 mm with a 0.2 s line, 2.49 mm with a 0.5 s
/// line). The price is overshoot: its gain against the true derivative
/// rises above 1 with frequency (at 100 Hz: 1.02 / 1.14 at 0.32 / 1 Hz for
/// a 0.2 s window, 1.04 / 1.27 for 0.3 s, 1.09 / 1.51 for 0.5 s). Every
/// follower feeds its neighbours' velocities forward (12), so on a long
/// path of followers a gain above 1 is a loop that grows: `large` with a
/// 0.5 s window settled into a 0.32 Hz limit cycle (analytic: 56 mm at
/// 20 s, six followers out of the hull; rendered, where 0.5 s was already
/// the default: 50–160 mm swings); with 0.3 s it converged to 3.2 mm, with
/// 0.2 s to 2.1 mm. A shorter window passes more noise: the slope's noise
/// gain is 3.7 / 7.8 / 13.8 s⁻¹ per metre of position noise for 0.5 / 0.3 /
/// 0.2 s, and at 1 px of jitter τ1's std over the last 10 s of `paper` is
/// 1.8–2.1 / 3.3–4.2 / 6.3–8.3 N·m (1.4–1.5 with the exact velocity).
/// And a short window does not tolerate latency: the positions are
/// reconstructed with the follower's own current pose, so with
/// `latency_frames = 5` its own motion feeds back into the estimate 50 ms
/// late, and `paper` (analytic, 20 s) ends 131 / 61 / 0.73 mm from its
/// targets with 0.2 / 0.3 / 0.5 s (0.64 mm with the exact velocity).
/// Hence the default `velocity_window_s` of 0.5 s, and `large.toml`'s own
/// 0.3 s: no one window suits every graph and latency, so it is a key.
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
