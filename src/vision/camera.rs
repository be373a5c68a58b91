//! Pinhole intrinsics and the exact projection of a point into a rectified
//! stereo pair, with field-of-view and behind-camera checks.
//!
//! Pixels follow OpenCV: u = column, v = row, pixel centres at integer
//! coordinates, top-left centre (0, 0); u = cx + f X/Z, v = cy + f Y/Z.
//! The image covers u ∈ [−0.5, W − 0.5], v ∈ [−0.5, H − 0.5].

use nalgebra::Vector3;

use super::lens::{Distortion, distort_pixel, undistort_pixel};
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

    /// The pixel (u, v) = (cx + f X/Z, cy + f Y/Z) of a point in the camera
    /// frame (Z > 0).
    pub fn project(&self, x_cam: &Vector3<f64>) -> [f64; 2] {
        [
            self.cx + self.focal_px * (x_cam[0] / x_cam[2]),
            self.cy + self.focal_px * (x_cam[1] / x_cam[2]),
        ]
    }

    /// Whether the paper's image coordinates (x, y) = (u − cx, v − cy)
    /// fall inside the image.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (u, v) = (x + self.cx, y + self.cy);
        (-0.5..=self.width as f64 - 0.5).contains(&u) && (-0.5..=self.height as f64 - 0.5).contains(&v)
    }
}

/// Why a neighbour gave no stereo observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotSeen {
    /// Behind the left camera or closer than the near plane.
    Behind,
    /// In front, but outside the left or the right image.
    OutOfView,
    /// No blob of its colour in the left (`right == false`) or right image.
    NotFound { right: bool },
    /// Its blob touches the image border (centroid unreliable).
    AtBorder,
    /// Left and right rows disagree by more than the tolerance, px.
    RowMismatch { dv: f64 },
    /// x1 − x2 ≤ 0: no positive disparity, no depth.
    NonPositiveDisparity { sigma: f64 },
    /// Blob area is this fraction of what the stereo depth predicts.
    PartiallyOccluded { area_ratio: f64 },
}

impl std::fmt::Display for NotSeen {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotSeen::Behind => write!(f, "is behind the camera"),
            NotSeen::OutOfView => write!(f, "is out of view"),
            NotSeen::NotFound { right } => {
                write!(f, "has no blob in the {} image", if *right { "right" } else { "left" })
            }
            NotSeen::AtBorder => write!(f, "touches the image border"),
            NotSeen::RowMismatch { dv } => write!(f, "has left and right rows {dv:.2} px apart"),
            NotSeen::NonPositiveDisparity { sigma } => write!(f, "has disparity σ = {sigma:.2} px ≤ 0"),
            NotSeen::PartiallyOccluded { area_ratio } => {
                write!(
                    f,
                    "shows {:.0} % of its expected area (partly occluded)",
                    100.0 * area_ratio
                )
            }
        }
    }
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

/// A stereo rig's cameras as they are and as the vision side believes
/// them: the true intrinsics and lenses make the image, the believed ones
/// map its pixels back to the pinhole image the controller works in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigCalibration {
    pub intrinsics: Intrinsics,
    /// True lenses, left and right.
    pub lens: [Distortion; 2],
    /// Believed intrinsics (the principal point may be off).
    pub assumed: Intrinsics,
    /// Believed lenses, left and right.
    pub assumed_lens: [Distortion; 2],
}

impl RigCalibration {
    /// Whether neither camera has a lens, truly or believed, and the
    /// principal point is believed where it is: measurements then take the
    /// pinhole path, bit for bit as before lenses existed.
    pub fn is_pinhole(&self) -> bool {
        self.lens.iter().chain(&self.assumed_lens).all(|d| d.is_none())
            && self.assumed.cx == self.intrinsics.cx
            && self.assumed.cy == self.intrinsics.cy
    }

    /// Where the pinhole pixel `pinhole` of camera `side` (0 left, 1
    /// right) lands in its image, through the true lens.
    pub fn image_of(&self, side: usize, pinhole: [f64; 2]) -> [f64; 2] {
        distort_pixel(&self.intrinsics, &self.lens[side], pinhole[0], pinhole[1])
    }

    /// The pinhole pixel the vision side takes an image pixel of camera
    /// `side` for (through the believed principal point and lens); `None`
    /// where the believed lens cannot be inverted there.
    pub fn believed_pinhole(&self, side: usize, image: [f64; 2]) -> Option<[f64; 2]> {
        undistort_pixel(&self.assumed, &self.assumed_lens[side], image[0], image[1])
    }
}

/// [`project_stereo`] through lenses: each camera's pinhole image of the
/// point goes through its true lens (field of view checked in the
/// distorted image) and back through the believed lens and principal
/// point, as the vision side would measure it from an exact centroid;
/// (x1, x2, y) are then taken about the believed principal point, y the
/// mean of the two rows as stereo matching takes it. With true beliefs
/// this is the pinhole observation (to the lens inversion's precision).
pub fn project_stereo_through_lens(
    rig: &RigCalibration,
    baseline: f64,
    left: &CameraPose,
    p_world: &Vector3<f64>,
) -> Result<StereoObservation, NotSeen> {
    let [l, r] = left.stereo_pair(baseline);
    project_views_through_lens(rig, [l.to_camera(p_world), r.to_camera(p_world)])
}

/// [`project_stereo_through_lens`] of a point at `x_views`: its place in
/// the left and in the right camera's frame (apart where the two cameras
/// saw it at different instants: a rolling shutter's rows).
pub fn project_views_through_lens(
    rig: &RigCalibration,
    x_views: [Vector3<f64>; 2],
) -> Result<StereoObservation, NotSeen> {
    let mut seen = [[0.0; 2]; 2];
    for (side, x_cam) in x_views.iter().enumerate() {
        if x_cam[2].is_nan() || x_cam[2] < rig.intrinsics.near {
            return Err(NotSeen::Behind);
        }
        let image = rig.image_of(side, rig.intrinsics.project(x_cam));
        let i = &rig.intrinsics;
        if !i.contains(image[0] - i.cx, image[1] - i.cy) {
            return Err(NotSeen::OutOfView);
        }
        seen[side] = rig.believed_pinhole(side, image).ok_or(NotSeen::OutOfView)?;
    }
    let c = &rig.assumed;
    Ok(StereoObservation {
        x1: seen[0][0] - c.cx,
        x2: seen[1][0] - c.cx,
        y: 0.5 * (seen[0][1] + seen[1][1]) - c.cy,
    })
}

/// The exact pinhole observation of a point at `x_views` (its place in
/// the left and in the right camera's frame, as
/// [`project_views_through_lens`] takes them): x1 and x2 its columns about
/// cx, y the mean of its rows about cy (as stereo matching takes it).
pub fn project_views(intrinsics: &Intrinsics, x_views: [Vector3<f64>; 2]) -> Result<StereoObservation, NotSeen> {
    let mut seen = [[0.0; 2]; 2];
    for (side, x_cam) in x_views.iter().enumerate() {
        if x_cam[2].is_nan() || x_cam[2] < intrinsics.near {
            return Err(NotSeen::Behind);
        }
        let [u, v] = intrinsics.project(x_cam);
        if !intrinsics.contains(u - intrinsics.cx, v - intrinsics.cy) {
            return Err(NotSeen::OutOfView);
        }
        seen[side] = [u, v];
    }
    Ok(StereoObservation {
        x1: seen[0][0] - intrinsics.cx,
        x2: seen[1][0] - intrinsics.cx,
        y: 0.5 * (seen[0][1] + seen[1][1]) - intrinsics.cy,
    })
}

/// The image of a sphere: an ellipse whose centre is not the projection of
/// the sphere's centre (docs/design.md §2). All in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereImage {
    /// Centre of the ellipse (u, v).
    pub centre: [f64; 2],
    /// Projection of the sphere's centre (u, v): the ground truth.
    pub centre_projection: [f64; 2],
    /// Semi-axis along the radial direction (from the principal point).
    pub semi_major: f64,
    /// Semi-axis across it.
    pub semi_minor: f64,
    /// Unit vector of the major axis in (u, v); (1, 0) on the optical axis.
    pub major_axis: [f64; 2],
}

impl SphereImage {
    /// Radius of the disc with the ellipse's area, √(ab).
    pub fn equivalent_radius(&self) -> f64 {
        (self.semi_major * self.semi_minor).sqrt()
    }

    /// The ellipse's area, π a b, px².
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.semi_major * self.semi_minor
    }

    /// `n` points of the ellipse's boundary, evenly spaced in its
    /// parametric angle, px.
    pub fn boundary(&self, n: usize) -> impl Iterator<Item = [f64; 2]> + '_ {
        let [mu, mv] = self.major_axis;
        (0..n).map(move |k| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            let (a, c) = (self.semi_major * t.cos(), self.semi_minor * t.sin());
            [self.centre[0] + a * mu - c * mv, self.centre[1] + a * mv + c * mu]
        })
    }

    /// Half the ellipse's extent along u and along v, px.
    pub fn half_extents(&self) -> [f64; 2] {
        let [du, dv] = self.major_axis;
        let (a2, b2) = (self.semi_major.powi(2), self.semi_minor.powi(2));
        [
            (a2 * du * du + b2 * dv * dv).sqrt(),
            (a2 * dv * dv + b2 * du * du).sqrt(),
        ]
    }
}

/// The exact image of a sphere of radius `r` centred at `x_cam` (camera
/// frame). The silhouette is a circular cone of half-angle α = asin(r/d)
/// about the ray to the centre, at angle θ from the optical axis; cut by the
/// image plane it is an ellipse with, in normalised units,
/// centre = (X/Z, Y/Z) · cos²θ / (cos²θ − sin²α), i.e. radially
/// ½ (tan(θ+α) + tan(θ−α)); semi-major ½ (tan(θ+α) − tan(θ−α)) =
/// sin α cos α / (cos²θ − sin²α); semi-minor sin α / √(cos²θ − sin²α).
/// `None` when the sphere is not entirely in front of the camera (Z ≤ r),
/// where the image is unbounded.
pub fn sphere_image(intrinsics: &Intrinsics, x_cam: &Vector3<f64>, r: f64) -> Option<SphereImage> {
    let d2 = x_cam.norm_squared();
    if x_cam[2].is_nan() || x_cam[2] <= r {
        return None;
    }
    let cos2_theta = x_cam[2] * x_cam[2] / d2;
    let sin2_alpha = r * r / d2;
    let denom = cos2_theta - sin2_alpha;
    let (xn, yn) = (x_cam[0] / x_cam[2], x_cam[1] / x_cam[2]);
    let k = cos2_theta / denom;
    let f = intrinsics.focal_px;
    let (sin_a, cos_a) = (sin2_alpha.sqrt(), (1.0 - sin2_alpha).sqrt());
    let radial = (xn * xn + yn * yn).sqrt();
    let major_axis = if radial > 0.0 {
        [xn / radial, yn / radial]
    } else {
        [1.0, 0.0]
    };
    Some(SphereImage {
        centre: [intrinsics.cx + f * xn * k, intrinsics.cy + f * yn * k],
        centre_projection: intrinsics.project(x_cam),
        semi_major: f * sin_a * cos_a / denom,
        semi_minor: f * sin_a / denom.sqrt(),
        major_axis,
    })
}
