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

/// How many σ of the rows' jitter the row check allows beyond
/// [`MatchParams::row_tolerance_px`]: v_L − v_R then scatters as
/// √(σ_L² + σ_R²), and 4σ refuses 6 in 10⁵ true pairs.
pub const ROW_GATE_SIGMAS: f64 = 4.0;

impl MatchParams {
    /// These tolerances for blobs whose centres carry jitter of σ_L and
    /// σ_R px (`vision::noise::CentroidJitter`): the row check widened by
    /// [`ROW_GATE_SIGMAS`] × √(σ_L² + σ_R²). Without it, 1 px of jitter
    /// would have refused half the pairs.
    pub fn for_jitter(&self, sigma_left_px: f64, sigma_right_px: f64) -> Self {
        Self {
            row_tolerance_px: self.row_tolerance_px + ROW_GATE_SIGMAS * sigma_left_px.hypot(sigma_right_px),
            ..*self
        }
    }
}

/// Pairs a robot's blobs. `stereo` is what the controller believes (f̂, B̂);
/// `radius` the marker radius. The partial-occlusion test compares the
/// blobs' areas with the area a sphere at the triangulated depth would
/// have, both in the controller's calibration: the depth comes from f̂ and
/// B̂, so the expected image does too (with the true f against f̂'s depth,
/// the ratio went as (f̂/f)², and below f̂ ≈ 0.87 f every neighbour would
/// have been refused as occluded).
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
    let believed = Intrinsics {
        focal_px: stereo.focal_px,
        ..*intrinsics
    };
    for (blob, centre) in [(left, c), (right, c - Vector3::new(stereo.baseline, 0.0, 0.0))] {
        if let Some(img) = sphere_image(&believed, &centre, radius) {
            let expected = img.area();
            let ratio = blob.area_px / expected;
            if ratio < params.min_area_ratio {
                return Err(NotSeen::PartiallyOccluded { area_ratio: ratio });
            }
        }
    }
    Ok(obs)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blob a sphere of radius `r` at `centre` (left camera frame)
    /// makes in the left or right image of the true rig.
    fn blob(intr: &Intrinsics, centre: &Vector3<f64>, r: f64) -> Blob {
        let img = sphere_image(intr, centre, r).unwrap();
        let [u, v] = img.centre_projection;
        Blob {
            robot: 0,
            area_px: img.area(),
            u,
            v,
            centroid_u: img.centre[0],
            centroid_v: img.centre[1],
            bbox: [100, 100, 120, 120],
            touches_border: false,
            rejected_components: 0,
        }
    }

    #[test]
    fn a_whole_marker_is_not_taken_as_occluded_whatever_the_focal_length_error() {
        let intr = Intrinsics::default();
        let (b, r) = (0.06, 0.008);
        let centre = Vector3::new(-0.09, 0.02, 0.35);
        let (left, right) = (
            blob(&intr, &centre, r),
            blob(&intr, &(centre - Vector3::new(b, 0.0, 0.0)), r),
        );
        for scale in [0.8, 1.0, 1.2] {
            let believed = StereoParams {
                focal_px: intr.focal_px * scale,
                baseline: b,
            };
            let seen = match_pair(Some(&left), Some(&right), &intr, &believed, r, &MatchParams::default());
            assert!(seen.is_ok(), "focal_scale {scale}: {seen:?}");
        }
        // Half of it hidden is still refused.
        let half = Blob {
            area_px: 0.5 * left.area_px,
            ..left
        };
        let believed = StereoParams {
            focal_px: intr.focal_px * 1.2,
            baseline: b,
        };
        assert!(matches!(
            match_pair(Some(&half), Some(&right), &intr, &believed, r, &MatchParams::default()),
            Err(NotSeen::PartiallyOccluded { .. })
        ));
    }
}
