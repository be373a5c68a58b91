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

    /// Joint angles that put the tip on the trajectory at time t.
    pub fn joint_angles(&self, arm: &ArmGeometry, t: f64) -> Result<Vector2<f64>, Unreachable> {
        inverse_kinematics(arm, &self.base, &self.tip(t), self.elbow)
    }
}
