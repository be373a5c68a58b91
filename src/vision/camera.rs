//! Pinhole intrinsics and the exact projection of a point into a rectified
//! stereo pair, with field-of-view and behind-camera checks.
//!
//! Pixels follow OpenCV: u = column, v = row, pixel centres at integer
//! coordinates, top-left centre (0, 0); u = cx + f X/Z, v = cy + f Y/Z.
//! The image covers u ∈ [−0.5, W − 0.5], v ∈ [−0.5, H − 0.5].

use nalgebra::Vector3;

use crate::model::kinematics::CameraPose;
use crate::model::stereo::{StereoObservation, StereoParams, observe_point};

/// Intrinsics shared by both cameras of the rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width W, px. Default 640.
    pub width: u32,
    /// Image height H, px. Default 640.
    pub height: u32,
    /// f, px. Default 400.
    pub focal_px: f64,
    /// Principal point column, px. Default (W − 1)/2.
    pub cx: f64,
    /// Principal point row, px. Default (H − 1)/2.
    pub cy: f64,
    /// Near clipping distance along the optical axis, m: a point closer
    /// than this (or behind the camera) is not seen. Default 0.01.
    pub near: f64,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::centred(640, 640, 400.0)
    }
}

impl Intrinsics {
    /// Intrinsics with the principal point at the image centre.
    pub fn centred(width: u32, height: u32, focal_px: f64) -> Self {
        Self {
            width,
            height,
            focal_px,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            near: 0.01,
        }
    }

    /// Whether the paper's image coordinates (x, y) = (u − cx, v − cy)
    /// fall inside the image.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (u, v) = (x + self.cx, y + self.cy);
        (-0.5..=self.width as f64 - 0.5).contains(&u) && (-0.5..=self.height as f64 - 0.5).contains(&v)
    }
}

/// Why a point gave no stereo observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotSeen {
    /// Behind the left camera or closer than the near plane.
    Behind,
    /// In front, but outside the left or the right image.
    OutOfView,
}

/// Exact projection of a world point into the stereo pair whose left camera
/// has pose `left` (the right camera is `baseline` along the camera x axis).
pub fn project_stereo(
    intrinsics: &Intrinsics,
    stereo: &StereoParams,
    left: &CameraPose,
    p_world: &Vector3<f64>,
) -> Result<StereoObservation, NotSeen> {
    let x_cam = left.to_camera(p_world);
    // Written so that a NaN depth also counts as not seen.
    if x_cam[2].is_nan() || x_cam[2] < intrinsics.near {
        return Err(NotSeen::Behind);
    }
    let obs = observe_point(stereo, &x_cam);
    if intrinsics.contains(obs.x1, obs.y) && intrinsics.contains(obs.x2, obs.y) {
        Ok(obs)
    } else {
        Err(NotSeen::OutOfView)
    }
}
