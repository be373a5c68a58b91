//! Planar 2-DOF arm kinematics and the eye-in-hand stereo mount.
//!
//! Conventions (docs/design.md §2): the arm moves in the plane z = 0 with
//! gravity along −y; joint angles are measured from the downward vertical,
//! as the paper's J_A and G imply, so a link at angle θ points along
//! (sin θ, −cos θ). The left camera sits `behind_tip` (Z_d) behind the tip
//! along link 2, `height` (z_L) above the plane, looking along link 2; the
//! right camera is `baseline` further along world +z (the camera x axis).

use nalgebra::{Matrix2, Matrix3, Matrix3x2, Matrix6x2, Vector2, Vector3};

/// Link lengths of a 2-DOF arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmGeometry {
    /// Length of link 1 (shoulder → elbow), m. Default 0.46.
    pub l1: f64,
    /// Length of link 2 (elbow → tip), m. Default 0.76.
    pub l2: f64,
}

impl Default for ArmGeometry {
    fn default() -> Self {
        Self { l1: 0.46, l2: 0.76 }
    }
}

/// Where the stereo pair sits on link 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoMount {
    /// Z_d: distance of the camera centres behind the tip along link 2, m.
    /// Default 0.30.
    pub behind_tip: f64,
    /// z_L: height of the left camera above the arm plane, m. Default 0.12.
    pub height: f64,
    /// B: distance between the optical centres, along the camera x axis
    /// (world +z), m. Default 0.06.
    pub baseline: f64,
}

impl Default for StereoMount {
    fn default() -> Self {
        Self {
            behind_tip: 0.30,
            height: 0.12,
            baseline: 0.06,
        }
    }
}

/// Unit vector of a link at absolute angle `theta` from the downward vertical.
#[inline]
fn along(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.sin(), -theta.cos())
}

/// Elbow position e = b + l1 (sin q1, −cos q1).
pub fn elbow(arm: &ArmGeometry, base: &Vector2<f64>, q: &Vector2<f64>) -> Vector2<f64> {
    base + arm.l1 * along(q[0])
}

/// Forward kinematics of the tip: p = e + l2 (sin q12, −cos q12).
pub fn tip(arm: &ArmGeometry, base: &Vector2<f64>, q: &Vector2<f64>) -> Vector2<f64> {
    elbow(arm, base, q) + arm.l2 * along(q[0] + q[1])
}

/// Direction of link 2, a = (sin q12, −cos q12): the cameras' optical axis.
pub fn link2_direction(q: &Vector2<f64>) -> Vector2<f64> {
    along(q[0] + q[1])
}

/// ∂p/∂q, the translational part of the paper's J_A (section 5).
pub fn tip_jacobian(arm: &ArmGeometry, q: &Vector2<f64>) -> Matrix2<f64> {
    let q12 = q[0] + q[1];
    let d1 = arm.l1 * Vector2::new(q[0].cos(), q[0].sin());
    let d12 = arm.l2 * Vector2::new(q12.cos(), q12.sin());
    Matrix2::from_columns(&[d1 + d12, d12])
}

/// Ideal tip velocity ṗ = (∂p/∂q) q̇.
pub fn tip_velocity(arm: &ArmGeometry, q: &Vector2<f64>, qdot: &Vector2<f64>) -> Vector2<f64> {
    tip_jacobian(arm, q) * qdot
}

/// ‖ṗ‖: the tip's velocity is the two links' velocities added, l₁ q̇₁ and
/// l₂ (q̇₁ + q̇₂), at the elbow angle q₂ to each other, so
/// ‖ṗ‖² = l₁² q̇₁² + l₂² (q̇₁ + q̇₂)² + 2 l₁ l₂ q̇₁ (q̇₁ + q̇₂) cos q₂
/// (one cosine, where [`tip_velocity`] takes four sines and cosines).
pub fn tip_speed(arm: &ArmGeometry, q: &Vector2<f64>, qdot: &Vector2<f64>) -> f64 {
    let (a, b) = (arm.l1 * qdot[0], arm.l2 * (qdot[0] + qdot[1]));
    (a * a + b * b + 2.0 * a * b * q[1].cos()).max(0.0).sqrt()
}

/// R_B^C: rotation from the world (base) frame to the left camera frame;
/// its rows are the camera axes in world coordinates:
/// x_c = world +z, y_c = (−cos q12, −sin q12, 0), z_c = a.
/// The paper prints the last row as (sin q12, cos q12, 0), which is not
/// orthogonal to the second; this is the corrected matrix (docs/design.md §2).
pub fn cam_from_world_rotation(q: &Vector2<f64>) -> Matrix3<f64> {
    let (s, c) = (q[0] + q[1]).sin_cos();
    Matrix3::new(0.0, 0.0, 1.0, -c, -s, 0.0, s, -c, 0.0)
}

/// Pose of a camera: its optical centre in the world and R_B^C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Optical centre in world coordinates, m.
    pub origin: Vector3<f64>,
    /// Rotation world → camera (rows are the camera axes in the world).
    pub cam_from_world: Matrix3<f64>,
}

impl CameraPose {
    /// A world point in this camera's frame: R (P − c).
    pub fn to_camera(&self, p_world: &Vector3<f64>) -> Vector3<f64> {
        self.cam_from_world * (p_world - self.origin)
    }

    /// A world-frame vector (velocity) in this camera's frame.
    pub fn rotate_to_camera(&self, v_world: &Vector3<f64>) -> Vector3<f64> {
        self.cam_from_world * v_world
    }

    /// A point of this camera's frame in the world: Rᵀ p + c (the inverse
    /// of [`CameraPose::to_camera`]).
    pub fn to_world(&self, p_camera: &Vector3<f64>) -> Vector3<f64> {
        self.cam_from_world.transpose() * p_camera + self.origin
    }

    /// A covariance of this camera's frame in the world: Rᵀ Σ R.
    pub fn covariance_to_world(&self, sigma_camera: &Matrix3<f64>) -> Matrix3<f64> {
        self.cam_from_world.transpose() * sigma_camera * self.cam_from_world
    }

    /// The rectified stereo pair whose left camera this is: [left, right],
    /// the right one `baseline` along the camera's x axis.
    pub fn stereo_pair(&self, baseline: f64) -> [CameraPose; 2] {
        [*self, self.right_of(baseline)]
    }

    /// The same camera displaced by `dx` along its own x axis (the right
    /// camera of a rectified pair is `right_of(baseline)`).
    pub fn right_of(&self, dx: f64) -> CameraPose {
        let x_axis = self.cam_from_world.row(0).transpose();
        CameraPose {
            origin: self.origin + dx * x_axis,
            cam_from_world: self.cam_from_world,
        }
    }
}

/// Pose of the left camera: centre (p − Z_d a, z_L), rotation R_B^C.
pub fn left_camera_pose(arm: &ArmGeometry, mount: &StereoMount, base: &Vector2<f64>, q: &Vector2<f64>) -> CameraPose {
    let c = tip(arm, base, q) - mount.behind_tip * link2_direction(q);
    CameraPose {
        origin: Vector3::new(c[0], c[1], mount.height),
        cam_from_world: cam_from_world_rotation(q),
    }
}

/// How a rigid stereo rig moves at an instant: its left camera's origin
/// velocity and the rig's angular velocity, both in the world.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraMotion {
    /// ȯ of the left camera's optical centre, m/s.
    pub origin_velocity: Vector3<f64>,
    /// ω, rad/s (about the world vertical on a planar arm).
    pub angular_velocity: Vector3<f64>,
}

impl CameraMotion {
    /// The velocity of a world point at `p` moving at `p_dot` relative to
    /// the rig, `origin` being the camera centre whose velocity
    /// `origin_velocity` is, in the world: ṗ − ȯ − ω × (p − o). Its
    /// camera-frame velocity in either camera of the pair is this rotated
    /// by that camera's R (the pair shares R, and a point fixed to the rig
    /// has the same relative velocity seen from any of its origins):
    /// d/dt R (p − o) = R (ṗ − ȯ − ω × (p − o)) for Ṙ = −R [ω]×.
    pub fn relative_velocity(&self, origin: &Vector3<f64>, p: &Vector3<f64>, p_dot: &Vector3<f64>) -> Vector3<f64> {
        p_dot - self.origin_velocity - self.angular_velocity.cross(&(p - origin))
    }

    /// The same motion with its origin velocity taken at the rig's point
    /// `to` instead of `from` (the right camera's from the left's):
    /// ȯ + ω × (to − from).
    pub fn moved(&self, from: &Vector3<f64>, to: &Vector3<f64>) -> CameraMotion {
        CameraMotion {
            origin_velocity: self.origin_velocity + self.angular_velocity.cross(&(to - from)),
            angular_velocity: self.angular_velocity,
        }
    }
}

/// The motion of the left camera at joint state (q, q̇): ȯ = J_c q̇
/// ([`camera_origin_jacobian`]) and ω = (0, 0, q̇₁ + q̇₂).
pub fn left_camera_motion(
    arm: &ArmGeometry,
    mount: &StereoMount,
    q: &Vector2<f64>,
    qdot: &Vector2<f64>,
) -> CameraMotion {
    CameraMotion {
        origin_velocity: camera_origin_jacobian(arm, mount, q) * qdot,
        angular_velocity: Vector3::new(0.0, 0.0, qdot[0] + qdot[1]),
    }
}

/// Jacobian of the camera origin c = p − Z_d a with respect to q, in world
/// coordinates (z row zero). Replaces the paper's end-effector J_A in (8):
/// the camera is Z_d behind the tip, so ċ = ṗ − Z_d ȧ (docs/design.md §2).
pub fn camera_origin_jacobian(arm: &ArmGeometry, mount: &StereoMount, q: &Vector2<f64>) -> Matrix3x2<f64> {
    let q12 = q[0] + q[1];
    // ∂a/∂q1 = ∂a/∂q2 = (cos q12, sin q12).
    let da = Vector2::new(q12.cos(), q12.sin());
    let jp = tip_jacobian(arm, q);
    let mut j = Matrix3x2::zeros();
    for col in 0..2 {
        let v = jp.column(col) - mount.behind_tip * da;
        j[(0, col)] = v[0];
        j[(1, col)] = v[1];
    }
    j
}

/// (8): the camera twist u^C = (T, ω) in the camera frame as a function of
/// q̇, i.e. [R 0; 0 R] [J_c; J_ω] with J_c the camera-origin Jacobian and
/// J_ω = [[0, 0], [0, 0], [1, 1]] (world angular velocity (0, 0, q̇12)).
/// In the camera frame the angular velocity is (q̇12, 0, 0).
pub fn camera_twist_jacobian(arm: &ArmGeometry, mount: &StereoMount, q: &Vector2<f64>) -> Matrix6x2<f64> {
    let r = cam_from_world_rotation(q);
    let lin = r * camera_origin_jacobian(arm, mount, q);
    let ang = r * Matrix3x2::new(0.0, 0.0, 0.0, 0.0, 1.0, 1.0);
    let mut j = Matrix6x2::zeros();
    j.fixed_view_mut::<3, 2>(0, 0).copy_from(&lin);
    j.fixed_view_mut::<3, 2>(3, 0).copy_from(&ang);
    j
}

/// Which of the two inverse-kinematics solutions to take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElbowBranch {
    /// Elbow on the upper side of the base–tip line (larger y; for a
    /// vertical line, the +x side).
    Up,
    /// Elbow on the other side.
    Down,
}

/// Why an inverse-kinematics query has no solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unreachable {
    /// Distance from base to the requested tip, m.
    pub distance: f64,
    /// Reachable annulus [|l1 − l2|, l1 + l2], m.
    pub min: f64,
    pub max: f64,
}

/// Inverse kinematics of the tip (law of cosines), with the elbow branch.
/// Angles follow the downward-vertical convention; q1 is wrapped to (−π, π].
pub fn inverse_kinematics(
    arm: &ArmGeometry,
    base: &Vector2<f64>,
    tip_target: &Vector2<f64>,
    branch: ElbowBranch,
) -> Result<Vector2<f64>, Unreachable> {
    let d = tip_target - base;
    let r = d.norm();
    let (min, max) = ((arm.l1 - arm.l2).abs(), arm.l1 + arm.l2);
    if !(r >= min && r <= max) {
        return Err(Unreachable { distance: r, min, max });
    }
    let c2 = ((r * r - arm.l1 * arm.l1 - arm.l2 * arm.l2) / (2.0 * arm.l1 * arm.l2)).clamp(-1.0, 1.0);
    // θ: angle of the base → tip line in the same convention, d = r (sin θ, −cos θ).
    let theta = d[0].atan2(-d[1]);
    // Normal pointing to the "upper" side of the line.
    let n = if d[0] > 0.0 || (d[0] == 0.0 && d[1] < 0.0) {
        Vector2::new(-d[1], d[0])
    } else {
        Vector2::new(d[1], -d[0])
    };
    let solve = |q2: f64| {
        let q1 = theta - (arm.l2 * q2.sin()).atan2(arm.l1 + arm.l2 * q2.cos());
        Vector2::new(wrap_angle(q1), q2)
    };
    let qa = solve(c2.acos());
    let qb = solve(-c2.acos());
    let up_a = (arm.l1 * along(qa[0])).dot(&n) >= 0.0;
    Ok(match (branch, up_a) {
        (ElbowBranch::Up, true) | (ElbowBranch::Down, false) => qa,
        _ => qb,
    })
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tip_speed_is_the_norm_of_tip_velocity() {
        let arm = ArmGeometry { l1: 0.46, l2: 0.76 };
        for k in 0..200 {
            let t = k as f64 * 0.37;
            let (q, qdot) = (
                Vector2::new(t.sin() * 3.0, (1.7 * t).cos() * 3.0),
                Vector2::new(2.0 * t.cos(), -1.3 * t.sin()),
            );
            let exact = tip_velocity(&arm, &q, &qdot).norm();
            assert!(
                (tip_speed(&arm, &q, &qdot) - exact).abs() < 1e-12,
                "{exact} at {q:?} {qdot:?}"
            );
        }
    }
}
