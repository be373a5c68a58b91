//! The binocular visual model of section 3 and the robot Jacobian of
//! section 4.1.
//!
//! Image coordinates are the paper's: x = u − cx, y = v − cy in pixels, f in
//! pixels (docs/design.md §2). A rectified pair: x1 and x2 are the left and
//! right columns of the same point, y its common row offset, and the
//! pseudo-depth is σ = x1 − x2 = f B / Z. The feature vector of a point is
//! m = (x1, y, σ). Error convention, stated once: e = m_d − m.

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x2, Matrix3x6, Matrix6x2, Vector3};

/// What a rectified stereo pair sees of one point, px (paper's x, y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoObservation {
    /// Column offset in the left image, x1 = u_L − cx.
    pub x1: f64,
    /// Column offset in the right image, x2 = u_R − cx.
    pub x2: f64,
    /// Row offset, y = v − cy (equal in both images of a rectified pair).
    pub y: f64,
}

impl StereoObservation {
    /// Pseudo-depth σ = x1 − x2 (section 3).
    pub fn sigma(&self) -> f64 {
        self.x1 - self.x2
    }

    /// Feature vector m = (x1, y, σ).
    pub fn features(&self) -> Vector3<f64> {
        Vector3::new(self.x1, self.y, self.sigma())
    }
}

/// Focal length and baseline: all the stereo model needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoParams {
    /// f, px. Default 400.
    pub focal_px: f64,
    /// B, m. Default 0.06.
    pub baseline: f64,
}

impl Default for StereoParams {
    fn default() -> Self {
        Self {
            focal_px: 400.0,
            baseline: 0.06,
        }
    }
}

/// (3): the point in the left camera frame from its stereo features,
/// X = x1 B/σ, Y = y B/σ, Z = f B/σ.
pub fn triangulate(p: &StereoParams, m: &Vector3<f64>) -> Vector3<f64> {
    let k = p.baseline / m[2];
    Vector3::new(m[0] * k, m[1] * k, p.focal_px * k)
}

/// (7): the features m = (f X/Z, f Y/Z, f B/Z) of a point in the left
/// camera frame (the inverse of (3)).
pub fn features_of_point(p: &StereoParams, x_cam: &Vector3<f64>) -> Vector3<f64> {
    let k = p.focal_px / x_cam[2];
    Vector3::new(x_cam[0] * k, x_cam[1] * k, p.baseline * k)
}

/// The stereo observation of a point given in the left camera frame.
pub fn observe_point(p: &StereoParams, x_cam: &Vector3<f64>) -> StereoObservation {
    let k = p.focal_px / x_cam[2];
    StereoObservation {
        x1: x_cam[0] * k,
        x2: (x_cam[0] - p.baseline) * k,
        y: x_cam[1] * k,
    }
}

/// J_image of (5): ṁ = J_image u^C + J_o v_o^C for a point with features m,
/// where u^C = (T, ω) is the camera twist and v_o^C the point's own
/// velocity, both in the left camera frame.
pub fn image_jacobian(p: &StereoParams, m: &Vector3<f64>) -> Matrix3x6<f64> {
    let (f, b) = (p.focal_px, p.baseline);
    let (x1, y, s) = (m[0], m[1], m[2]);
    Matrix3x6::new(
        -s / b,
        0.0,
        x1 * s / (f * b),
        x1 * y / f,
        -(f * f + x1 * x1) / f,
        y,
        0.0,
        -s / b,
        y * s / (f * b),
        (f * f + y * y) / f,
        -x1 * y / f,
        -x1,
        0.0,
        0.0,
        s * s / (f * b),
        y * s / f,
        -x1 * s / f,
        0.0,
    )
}

/// J_o of (5): the features' response to the point's own velocity.
pub fn object_jacobian(p: &StereoParams, m: &Vector3<f64>) -> Matrix3<f64> {
    let (f, b) = (p.focal_px, p.baseline);
    let (x1, y, s) = (m[0], m[1], m[2]);
    Matrix3::new(
        s / b,
        0.0,
        -x1 * s / (f * b),
        0.0,
        s / b,
        -y * s / (f * b),
        0.0,
        0.0,
        -s * s / (f * b),
    )
}

/// Robot Jacobian J_i of (9)–(10): J_image · [R 0; 0 R][I 0; 0 T] J_A,
/// with the bracketed product given as the camera twist Jacobian (see
/// [`crate::model::kinematics::camera_twist_jacobian`]).
pub fn robot_jacobian(image_jacobian: &Matrix3x6<f64>, twist_jacobian: &Matrix6x2<f64>) -> Matrix3x2<f64> {
    image_jacobian * twist_jacobian
}

/// (6): the target point in the follower's left camera frame, the weighted
/// mean of the neighbours' triangulated points C_j^i. `neighbours` yields
/// (a_ij, C_j^i); returns `None` when the weights sum to zero.
pub fn target_point(neighbours: impl IntoIterator<Item = (f64, Vector3<f64>)>) -> Option<Vector3<f64>> {
    let (mut sum, mut wsum) = (Vector3::zeros(), 0.0);
    for (w, c) in neighbours {
        sum += w * c;
        wsum += w;
    }
    (wsum > 0.0).then(|| sum / wsum)
}

/// Variable damping of the pseudo-inverse (Nakamura & Hanafusa; Maciejewski
/// & Klein): none while the smallest singular value s_min of J stays above
/// `threshold`, then λ² = (1 − (s_min/threshold)²) λ_max².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    /// s_min below which damping starts, px/rad.
    pub threshold: f64,
    /// λ_max, the damping at s_min = 0, px/rad.
    pub max: f64,
}

/// The result of [`damped_pseudo_inverse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PseudoInverse {
    /// J⁺ = (JᵀJ + λ² I)⁻¹ Jᵀ.
    pub pinv: Matrix2x3<f64>,
    /// Smallest singular value of J.
    pub s_min: f64,
    /// λ² actually used (0 when undamped).
    pub lambda_sq: f64,
}

impl PseudoInverse {
    pub fn damped(&self) -> bool {
        self.lambda_sq > 0.0
    }
}

/// Damped left pseudo-inverse of the 3×2 robot Jacobian. J has rank 2 away
/// from singular configurations, so the 2×2 normal matrix JᵀJ is the one to
/// regularise (JJᵀ is always singular).
pub fn damped_pseudo_inverse(j: &Matrix3x2<f64>, damping: &Damping) -> PseudoInverse {
    let jtj: Matrix2<f64> = j.transpose() * j;
    // Smallest eigenvalue of the symmetric 2×2 JᵀJ, closed form.
    let (a, b, d) = (jtj[(0, 0)], jtj[(0, 1)], jtj[(1, 1)]);
    let mean = 0.5 * (a + d);
    let radius = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let s_min = (mean - radius).max(0.0).sqrt();
    let lambda_sq = if s_min < damping.threshold {
        (1.0 - (s_min / damping.threshold).powi(2)) * damping.max * damping.max
    } else {
        0.0
    };
    let n = jtj + Matrix2::identity() * lambda_sq;
    let pinv = match n.try_inverse() {
        Some(inv) => inv * j.transpose(),
        // Exactly singular with damping switched off: command no motion.
        None => Matrix2x3::zeros(),
    };
    PseudoInverse { pinv, s_min, lambda_sq }
}
