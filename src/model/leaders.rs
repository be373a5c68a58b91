//! Dynamic leaders (section 5): kinematic 2-DOF arms whose tips follow
//! tip0 + A ∘ sin(ω t + φ) (component-wise), joint angles by inverse
//! kinematics on a fixed elbow branch.

use nalgebra::Vector2;

use super::kinematics::{ArmGeometry, ElbowBranch, Unreachable, inverse_kinematics};

/// One leader's arm and tip trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderTrajectory {
    /// Base of the arm in the world, m.
    pub base: Vector2<f64>,
    /// Centre of the tip's oscillation, m.
    pub tip0: Vector2<f64>,
    /// A: amplitude per axis, m. Paper default (0.03, 0.04).
    pub amplitude: Vector2<f64>,
    /// ω: angular frequency per axis, rad/s. Paper default (0.30, 0.15).
    pub omega: Vector2<f64>,
    /// φ: phase per axis, rad. Default (0, 0).
    pub phase: Vector2<f64>,
    /// Inverse-kinematics branch. Default up.
    pub elbow: ElbowBranch,
}

impl LeaderTrajectory {
    /// Tip position at time t.
    pub fn tip(&self, t: f64) -> Vector2<f64> {
        self.tip0
            + self
                .amplitude
                .component_mul(&(self.omega * t + self.phase).map(f64::sin))
    }

    /// Tip velocity at time t (exact derivative of [`Self::tip`]).
    pub fn tip_velocity(&self, t: f64) -> Vector2<f64> {
        self.amplitude
            .component_mul(&self.omega)
            .component_mul(&(self.omega * t + self.phase).map(f64::cos))
    }

    /// The most the tip's speed reaches over [t0, t1]: per axis |A ω| where
    /// ω t + φ passes a multiple of π in the interval (cos = ±1), else the
    /// larger of its ends; the speed is at most the norm of the two axes'
    /// maxima.
    pub fn peak_tip_speed(&self, t0: f64, t1: f64) -> f64 {
        let axis = |k: usize| {
            let (a, b) = (self.omega[k] * t0 + self.phase[k], self.omega[k] * t1 + self.phase[k]);
            let (lo, hi) = (a.min(b), a.max(b));
            let crest = (lo / std::f64::consts::PI).ceil() * std::f64::consts::PI <= hi;
            let cos = if crest { 1.0 } else { a.cos().abs().max(b.cos().abs()) };
            (self.amplitude[k] * self.omega[k]).abs() * cos
        };
        axis(0).hypot(axis(1))
    }

    /// Joint angles that put the tip on the trajectory at time t.
    pub fn joint_angles(&self, arm: &ArmGeometry, t: f64) -> Result<Vector2<f64>, Unreachable> {
        inverse_kinematics(arm, &self.base, &self.tip(t), self.elbow)
    }

    /// The first time in [0, `duration`] at which the tip leaves the arm's
    /// reachable annulus [|l1 − l2|, l1 + l2], with the tip there, or
    /// `None` if it never does, looking at no more than about `samples`
    /// instants.
    ///
    /// The distance d(t) from the base changes no faster than L = ‖A ∘ ω‖,
    /// so from a sample with margin μ to the annulus' edges the tip cannot
    /// leave it for μ/L: the search steps by that, which is exact wherever
    /// μ > L·h_min, and resolves trajectories that graze an edge at h_min =
    /// 1/64 of the fastest axis' period (or coarser, to stay within
    /// `samples`).
    pub fn leaves_reach(&self, arm: &ArmGeometry, duration: f64, samples: usize) -> Option<(f64, Vector2<f64>)> {
        let (min, max) = ((arm.l1 - arm.l2).abs(), arm.l1 + arm.l2);
        let speed = self.amplitude.component_mul(&self.omega).norm();
        let omega_max = self.omega.abs().max();
        let h_min = if omega_max > 0.0 {
            (std::f64::consts::TAU / omega_max / 64.0).max(duration / samples.max(1) as f64)
        } else {
            duration
        };
        let mut t = 0.0;
        loop {
            let p = self.tip(t);
            let d = (p - self.base).norm();
            let margin = (d - min).min(max - d);
            if margin.is_nan() || margin < 0.0 {
                return Some((t, p));
            }
            if t >= duration {
                return None;
            }
            let step = if speed > 0.0 {
                (margin / speed).max(h_min)
            } else {
                duration
            };
            t = (t + step).min(duration);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::kinematics::ElbowBranch;

    #[test]
    fn the_peak_tip_speed_bounds_every_instant_of_the_interval_and_meets_the_crest() {
        let leader = LeaderTrajectory {
            base: Vector2::zeros(),
            tip0: Vector2::new(0.5, 0.5),
            amplitude: Vector2::new(0.03, -0.04),
            omega: Vector2::new(7.0, -3.0),
            phase: Vector2::new(0.2, 1.1),
            elbow: ElbowBranch::Up,
        };
        for k in 0..400 {
            let (t0, t1) = (k as f64 * 0.0137, k as f64 * 0.0137 + 0.01 * (1 + k % 7) as f64);
            let peak = leader.peak_tip_speed(t0, t1);
            let sampled = (0..=1000)
                .map(|i| leader.tip_velocity(t0 + (t1 - t0) * i as f64 / 1000.0).norm())
                .fold(0.0, f64::max);
            assert!(sampled <= peak + 1e-12, "{sampled} > {peak} over [{t0}, {t1}]");
        }
        // One axis moving, over an interval holding its crest: exactly |A ω|.
        let one = LeaderTrajectory {
            amplitude: Vector2::new(0.03, 0.0),
            ..leader.clone()
        };
        let crest = -0.2 / 7.0 + std::f64::consts::PI / 7.0;
        assert!((one.peak_tip_speed(crest - 0.01, crest + 0.01) - 0.21).abs() < 1e-12);
        // Without a crest inside, its larger end.
        let (a, b) = (crest + 0.05, crest + 0.1);
        assert!((one.peak_tip_speed(a, b) - one.tip_velocity(a).norm()).abs() < 1e-12);
    }
}
