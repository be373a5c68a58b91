//! Stereo matching: the left and right blobs of one robot → (x1, x2, y),
//! or the reason there is no measurement.

use nalgebra::Vector3;

use super::camera::{Intrinsics, NotSeen, sphere_image};
use super::extract::Blob;
use crate::model::stereo::{StereoObservation, StereoParams, triangulate};

/// Tolerances of the matcher.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchParams {
    /// Largest |v_L − v_R| of a rectified pair, px. Default 1.
    pub row_tolerance_px: f64,
    /// Smallest blob area, as a fraction of the area the stereo depth
    /// predicts for a sphere of the marker radius, before the blob is taken
    /// as partly hidden. Default 0.75.
    pub min_area_ratio: f64,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            row_tolerance_px: 1.0,
            min_area_ratio: 0.75,
        }
    }
}

/// Pairs a robot's blobs. `stereo` is what the controller believes (f̂, B̂);
/// `radius` the marker radius.
pub fn match_pair(
    left: Option<&Blob>,
    right: Option<&Blob>,
    intrinsics: &Intrinsics,
    stereo: &StereoParams,
    radius: f64,
    params: &MatchParams,
) -> Result<StereoObservation, NotSeen> {
    let left = left.ok_or(NotSeen::NotFound { right: false })?;
    let right = right.ok_or(NotSeen::NotFound { right: true })?;
    if left.touches_border || right.touches_border {
        return Err(NotSeen::AtBorder);
    }
    let dv = left.v - right.v;
    if dv.abs() > params.row_tolerance_px {
        return Err(NotSeen::RowMismatch { dv });
    }
    let obs = StereoObservation {
        x1: left.u - intrinsics.cx,
        x2: right.u - intrinsics.cx,
        y: 0.5 * (left.v + right.v) - intrinsics.cy,
    };
    if obs.sigma() <= 0.0 {
        return Err(NotSeen::NonPositiveDisparity { sigma: obs.sigma() });
    }
    let c = triangulate(stereo, &obs.features());
    for (blob, centre) in [(left, c), (right, c - Vector3::new(stereo.baseline, 0.0, 0.0))] {
        if let Some(img) = sphere_image(intrinsics, &centre, radius) {
            let expected = std::f64::consts::PI * img.semi_major * img.semi_minor;
            let ratio = blob.area_px / expected;
            if ratio < params.min_area_ratio {
                return Err(NotSeen::PartiallyOccluded { area_ratio: ratio });
            }
        }
    }
    Ok(obs)
}
