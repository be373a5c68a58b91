//! Ground truth from the exact camera model: where every marker's image
//! lies in every view (`features.json`), and why a neighbour that went
//! unmeasured was lost (a rendered run checks every loss against it, so
//! that an occlusion is told from an extractor failure). Numbers in,
//! numbers out: robots are indices, followers first.

use nalgebra::Vector3;

use super::camera::{Intrinsics, sphere_image};
use super::extract::Blob;
use super::lens::{Distortion, distort_pixel};
use super::rolling::{MovingPoint, RollingShutter, rolling_centre};
use crate::model::kinematics::CameraPose;

/// The true reason a neighbour went unmeasured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossCause {
    /// Its marker's image is not entirely inside both images.
    OutOfView,
    /// Robot `by`'s marker is in front of it and their images overlap.
    Occluded { by: usize },
    /// Nothing in the true scene explains the loss (an extractor failure).
    Unexplained,
}

impl std::fmt::Display for LossCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LossCause::OutOfView => write!(f, "out of view"),
            LossCause::Occluded { by } => write!(f, "occluded by robot #{}", by + 1),
            LossCause::Unexplained => write!(f, "unexplained"),
        }
    }
}

/// What the true scene says about the follower whose left camera is `left`
/// not measuring robot `j` (markers of radius `radius` at `markers`): out
/// of view if j's image ellipse is not inside both images, occluded if a
/// nearer marker's ellipse overlaps it, else unexplained.
pub fn loss_cause(
    intr: &Intrinsics,
    baseline: f64,
    radius: f64,
    left: &CameraPose,
    markers: &[Vector3<f64>],
    j: usize,
) -> LossCause {
    for pose in left.stereo_pair(baseline) {
        let xj = pose.to_camera(&markers[j]);
        let Some(ej) = sphere_image(intr, &xj, radius) else {
            return LossCause::OutOfView;
        };
        let reach = ej.semi_major + 1.0;
        let [u, v] = ej.centre;
        if u - reach < 0.0
            || v - reach < 0.0
            || u + reach > intr.width as f64 - 1.0
            || v + reach > intr.height as f64 - 1.0
        {
            return LossCause::OutOfView;
        }
        for (k, other) in markers.iter().enumerate() {
            if k == j {
                continue;
            }
            let xk = pose.to_camera(other);
            if xk.norm() >= xj.norm() {
                continue;
            }
            if let Some(ek) = sphere_image(intr, &xk, radius) {
                let d = ((ek.centre[0] - u).powi(2) + (ek.centre[1] - v).powi(2)).sqrt();
                if d < ej.semi_major + ek.semi_major + 1.0 {
                    return LossCause::Occluded { by: k };
                }
            }
        }
    }
    LossCause::Unexplained
}

/// One marker in one view: the exact projection of its centre and its
/// image ellipse, and what the extractor found of it.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTruth {
    /// Robot index (followers first).
    pub robot: usize,
    /// Whether this is the observing follower's own marker.
    pub own: bool,
    /// Projection of the sphere centre, px.
    pub truth_u: f64,
    pub truth_v: f64,
    /// Read by a rolling shutter (`None` for a global one): the
    /// projection of the sphere centre where it was when the rows holding
    /// its image were read ([`add_rolling`]), px.
    pub truth_rolling: Option<[f64; 2]>,
    /// Radius of the disc with the image ellipse's area, px.
    pub truth_radius_px: f64,
    /// Centre and semi-axes of the image ellipse, px.
    pub ellipse_u: f64,
    pub ellipse_v: f64,
    pub semi_major_px: f64,
    pub semi_minor_px: f64,
    /// What the extractor found in the rendered image (projection of the
    /// centre, sphere bias corrected) and the blob's area; `None` where it
    /// found no blob of this colour or none was run.
    pub u: Option<f64>,
    pub v: Option<f64>,
    pub area_px: Option<f64>,
    /// Through a lens (`None` for the pinhole): the sphere centre's image
    /// through the true lens, px ...
    pub truth_distorted: Option<[f64; 2]>,
    /// ... and the extractor's blob centroid in the image.
    pub distorted: Option<[f64; 2]>,
}

/// Which camera of a follower's pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// One view's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewTruth {
    /// The observing follower's index.
    pub follower: usize,
    pub side: Side,
    pub markers: Vec<MarkerTruth>,
}

/// What each camera sees, in the order F1 left, F1 right, F2 left, …
/// (`cameras` are the followers' left-camera poses): every marker whose
/// image ellipse lies in front of the camera and whose centre falls inside
/// the image (occlusion is not considered here). With `lens` (left and
/// right) the centre's image is taken through it, inside the image.
pub fn stereo_truth(
    intr: &Intrinsics,
    lens: Option<&[Distortion; 2]>,
    baseline: f64,
    radius: f64,
    cameras: &[CameraPose],
    markers: &[Vector3<f64>],
) -> Vec<ViewTruth> {
    let mut out = Vec::with_capacity(2 * cameras.len());
    for (i, left) in cameras.iter().enumerate() {
        for (k, (side, pose)) in [Side::Left, Side::Right]
            .into_iter()
            .zip(left.stereo_pair(baseline))
            .enumerate()
        {
            let markers = markers
                .iter()
                .enumerate()
                .filter_map(|(j, p)| {
                    let img = sphere_image(intr, &pose.to_camera(p), radius)?;
                    let [u, v] = img.centre_projection;
                    let truth_distorted = lens.map(|l| distort_pixel(intr, &l[k], u, v));
                    let [iu, iv] = truth_distorted.unwrap_or([u, v]);
                    intr.contains(iu - intr.cx, iv - intr.cy).then(|| MarkerTruth {
                        robot: j,
                        own: j == i,
                        truth_u: u,
                        truth_v: v,
                        truth_rolling: None,
                        truth_radius_px: img.equivalent_radius(),
                        ellipse_u: img.centre[0],
                        ellipse_v: img.centre[1],
                        semi_major_px: img.semi_major,
                        semi_minor_px: img.semi_minor,
                        u: None,
                        v: None,
                        area_px: None,
                        truth_distorted,
                        distorted: None,
                    })
                })
                .collect();
            out.push(ViewTruth {
                follower: i,
                side,
                markers,
            });
        }
    }
    out
}

/// Fills each marker's `truth_rolling` for cameras read by `shutter`
/// (`lens`: left and right, where they have one), `moving(view, robot)`
/// being the robot's marker moving in the view's camera frame.
pub fn add_rolling(
    truth: &mut [ViewTruth],
    intr: &Intrinsics,
    lens: Option<&[Distortion; 2]>,
    shutter: &RollingShutter,
    radius: f64,
    moving: impl Fn(usize, usize) -> MovingPoint,
) {
    for (k, view) in truth.iter_mut().enumerate() {
        for m in &mut view.markers {
            let seen = rolling_centre(intr, lens.map(|l| &l[k % 2]), shutter, &moving(k, m.robot), radius);
            m.truth_rolling = seen.map(|(x, _)| intr.project(&x));
        }
    }
}

/// Fills each marker's `u`, `v`, `area_px` with the blob the extractor
/// found of it in the matching view (`blobs`: per view, in `truth`'s order).
pub fn add_extracted(truth: &mut [ViewTruth], blobs: &[Vec<Blob>]) {
    for (view, found) in truth.iter_mut().zip(blobs) {
        for m in &mut view.markers {
            if let Some(b) = found.iter().find(|b| b.robot == m.robot) {
                m.u = Some(b.u);
                m.v = Some(b.v);
                m.area_px = Some(b.area_px);
                if m.truth_distorted.is_some() {
                    m.distorted = Some([b.centroid_u, b.centroid_v]);
                }
            }
        }
    }
}
