//! View and projection matrices for the GPU, built from the same camera
//! pose and intrinsics the model uses (`model::kinematics::CameraPose`,
//! `vision::camera::Intrinsics`): the shader receives a finished matrix and
//! holds no geometry of its own.
//!
//! Camera frame as in the model: x → +u (columns), y → +v (rows), z along
//! the optical axis. Pixel centres are at integer (u, v) (OpenCV); wgpu's
//! framebuffer puts pixel (0, 0)'s centre at (0.5, 0.5), so
//! x_fb = u + 0.5 and y_fb = v + 0.5, and NDC is x = 2 x_fb/W − 1,
//! y = 1 − 2 y_fb/H, depth z ∈ [0, 1] from `near` to `far`.

use nalgebra::{Matrix4, Vector3};

use crate::model::kinematics::CameraPose;
use crate::vision::camera::Intrinsics;

/// Far plane of the stereo cameras, m: beyond any scene of arms on a
/// tabletop; depth precision with near = 0.01 m is ample for its use
/// (ordering markers millimetres apart at under a metre).
pub const FAR_PLANE: f64 = 20.0;

/// World → camera (4×4), X_c = R (P − c).
pub fn view_matrix(pose: &CameraPose) -> Matrix4<f64> {
    let r = pose.cam_from_world;
    let t = -(r * pose.origin);
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
    m
}

/// Camera → clip space for a pinhole camera with these intrinsics:
/// u = cx + f X/Z, v = cy + f Y/Z exactly, at pixel centres.
pub fn pinhole_projection(intr: &Intrinsics, far: f64) -> Matrix4<f64> {
    let (w, h) = (intr.width as f64, intr.height as f64);
    let (f, near) = (intr.focal_px, intr.near);
    let a = far / (far - near);
    Matrix4::new(
        2.0 * f / w,
        0.0,
        2.0 * (intr.cx + 0.5) / w - 1.0,
        0.0,
        0.0,
        -2.0 * f / h,
        1.0 - 2.0 * (intr.cy + 0.5) / h,
        0.0,
        0.0,
        0.0,
        a,
        -a * near,
        0.0,
        0.0,
        1.0,
        0.0,
    )
}

/// Where a world point lands in pixels through `view_proj` (the inverse of
/// the framebuffer mapping above); used to check the matrices against the
/// model's projection.
pub fn project_through(view_proj: &Matrix4<f64>, width: u32, height: u32, p: &Vector3<f64>) -> [f64; 2] {
    let c = view_proj * p.push(1.0);
    let (x, y) = (c[0] / c[3], c[1] / c[3]);
    [
        (x + 1.0) * 0.5 * width as f64 - 0.5,
        (1.0 - y) * 0.5 * height as f64 - 0.5,
    ]
}

/// The overview camera: orthographic, looking down −z onto the arm plane,
/// world x → image right, world y → image up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overview {
    /// Image size, px.
    pub width: u32,
    pub height: u32,
    /// World rectangle shown: [x_min, x_max, y_min, y_max], m.
    pub region: [f64; 4],
}

impl Overview {
    /// The smallest rectangle with the image's aspect ratio that holds
    /// `points` with `margin` metres around them.
    pub fn fitting(width: u32, height: u32, points: impl IntoIterator<Item = [f64; 2]>, margin: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !lo[0].is_finite() {
            (lo, hi) = ([-1.0, -1.0], [1.0, 1.0]);
        }
        let (mut sx, mut sy) = (hi[0] - lo[0] + 2.0 * margin, hi[1] - lo[1] + 2.0 * margin);
        let aspect = width as f64 / height as f64;
        if sx / sy < aspect {
            sx = sy * aspect;
        } else {
            sy = sx / aspect;
        }
        let (mx, my) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
        Self {
            width,
            height,
            region: [mx - 0.5 * sx, mx + 0.5 * sx, my - 0.5 * sy, my + 0.5 * sy],
        }
    }

    /// Size of one pixel in the world, m.
    pub fn pixel_size(&self) -> f64 {
        (self.region[1] - self.region[0]) / self.width as f64
    }

    /// The overview as a view to render (the world frame is its camera
    /// frame).
    pub fn view_spec(&self) -> super::ViewSpec {
        super::ViewSpec {
            view: Matrix4::identity(),
            proj: self.view_proj(),
            pinhole: None,
            lens: None,
            rolling: None,
        }
    }

    /// World → clip space; depth spans z ∈ [−1, 1] m (top at depth 0).
    pub fn view_proj(&self) -> Matrix4<f64> {
        let [x0, x1, y0, y1] = self.region;
        let (z_top, z_bottom) = (1.0, -1.0);
        Matrix4::new(
            2.0 / (x1 - x0),
            0.0,
            0.0,
            -(x1 + x0) / (x1 - x0),
            0.0,
            2.0 / (y1 - y0),
            0.0,
            -(y1 + y0) / (y1 - y0),
            0.0,
            0.0,
            -1.0 / (z_top - z_bottom),
            z_top / (z_top - z_bottom),
            0.0,
            0.0,
            0.0,
            1.0,
        )
    }
}

/// A 4×4 matrix as the column-major f32 array WGSL's mat4x4 expects.
pub fn to_gpu(m: &Matrix4<f64>) -> [[f32; 4]; 4] {
    let mut out = [[0.0f32; 4]; 4];
    for (c, col) in out.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = m[(r, c)] as f32;
        }
    }
    out
}

/// The pinhole view of a camera at `pose` with `intrinsics` (no lens).
pub fn pinhole_view(intrinsics: &Intrinsics, pose: &CameraPose) -> super::ViewSpec {
    super::ViewSpec {
        view: view_matrix(pose),
        proj: pinhole_projection(intrinsics, FAR_PLANE),
        pinhole: Some(*intrinsics),
        lens: None,
        rolling: None,
    }
}

/// Every follower's left and right camera, in the order F1 left, F1
/// right, F2 left, …, from the left-camera poses in `cameras`.
pub fn stereo_views(intrinsics: &Intrinsics, baseline: f64, cameras: &[CameraPose]) -> Vec<super::ViewSpec> {
    cameras
        .iter()
        .flat_map(|left| left.stereo_pair(baseline))
        .map(|pose| pinhole_view(intrinsics, &pose))
        .collect()
}
