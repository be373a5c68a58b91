//! What a follower believes of its cameras and its arm: one value, made
//! once when a scenario is validated from the truth and the `[noise]`
//! calibration keys, and used everywhere the follower computes — the
//! undistortion and the sphere-bias correction (f̂, ĉ, its lenses), the
//! triangulation and the area test of stereo matching (f̂, B̂), J_i, its
//! cameras' poses and a `model` set-point (its links and its mount). The
//! truth (`Scenario::intrinsics`, `lens`, `arm`, `mount`, `stereo`) only
//! makes the images and the plant's motion and scores the run
//! (tests/core/truth_reads.rs holds the list of where it is read).

use crate::model::kinematics::{ArmGeometry, StereoMount};
use crate::model::stereo::StereoParams;
use crate::vision::camera::Intrinsics;
use crate::vision::lens::Distortion;

use super::options::NoiseParams;

/// A follower's believed rig and arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    /// The intrinsics: f̂ = f × `focal_scale`, the principal point moved
    /// by `principal_point_error`.
    pub intrinsics: Intrinsics,
    /// The lenses, left and right: `assumed_distortion`, default the true
    /// ones.
    pub lens: [Distortion; 2],
    /// f̂ and B̂ = B × `baseline_scale`: what the stereo model of the law
    /// (triangulation, image Jacobian) takes.
    pub stereo: StereoParams,
    /// The links × `link_length_scale`.
    pub arm: ArmGeometry,
    /// Z_d and z_L offset by `camera_offset_error_m`, and B̂.
    pub mount: StereoMount,
}

impl Belief {
    /// The belief `noise` gives of the true camera, lenses, arm and mount;
    /// `assumed_lens` the lenses already checked (`assumed_distortion`).
    pub(super) fn new(
        intrinsics: &Intrinsics,
        assumed_lens: [Distortion; 2],
        arm: &ArmGeometry,
        mount: &StereoMount,
        noise: &NoiseParams,
    ) -> Self {
        let [du, dv] = noise.principal_point_error;
        let intrinsics = Intrinsics {
            focal_px: intrinsics.focal_px * noise.focal_scale,
            cx: intrinsics.cx + du,
            cy: intrinsics.cy + dv,
            ..*intrinsics
        };
        let mount = noise.believed_mount(mount);
        Self {
            intrinsics,
            lens: assumed_lens,
            stereo: StereoParams {
                focal_px: intrinsics.focal_px,
                baseline: mount.baseline,
            },
            arm: noise.believed_arm(arm),
            mount,
        }
    }
}
