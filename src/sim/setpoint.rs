//! The desired features m_d of one follower (`[controller] desired`).
//!
//! `model`: m_d = (f̂ (h − z_L)/Z_d, 0, f̂ B̂/Z_d), computed from the rig's
//! dimensions with the controller's calibration — so a calibration error
//! is a set-point error (with f̂ = 1.05 f the followers ended 37–58 mm
//! from their targets while the image error looked converged).
//!
//! `taught` (the default): m_d is the follower's own marker as its own
//! cameras measure it, which is exactly where the target point must
//! appear for the tip to be on it. Triangulating, averaging and
//! reprojecting the neighbours (6)–(7) is invariant to f̂ and B̂ in pixel
//! space, so with a taught m_d the equilibrium puts the tip on the target
//! whatever the calibration. The set-point is the mean of the first
//! [`TEACH_FRAMES`] measurements, and is taught again from the latest
//! [`TEACH_FRAMES`] if that many in a row all lie more than
//! [`RETEACH_PX`] from it (the view of the own marker changed).

use nalgebra::Vector3;

use crate::model::stereo::StereoObservation;
use crate::scenario::Desired;

/// Frames averaged into a taught set-point.
pub const TEACH_FRAMES: usize = 10;
/// How far (‖Δm‖, px) consecutive measurements of the own marker must all
/// lie from the taught m_d for the set-point to be taught again.
pub const RETEACH_PX: f64 = 0.5;

/// One follower's set-point.
#[derive(Debug, Clone)]
pub(super) struct SetPoint {
    mode: Desired,
    m_d: Vector3<f64>,
    /// Measurements averaged so far (taught), at most [`TEACH_FRAMES`].
    taught_from: usize,
    /// Consecutive measurements far from m_d, newest last.
    deviating: Vec<Vector3<f64>>,
    /// How many times m_d was taught (the first teaching included).
    pub teachings: usize,
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Taught {
    /// Nothing new.
    No,
    /// The first measurement set m_d.
    First,
    /// The view had changed: m_d taught again.
    Again { moved_px: f64 },
}

impl SetPoint {
    /// Starts from `model` m_d; a taught set-point replaces it at the first
    /// measurement of the own marker.
    pub fn new(mode: Desired, model: Vector3<f64>) -> Self {
        Self {
            mode,
            m_d: model,
            taught_from: 0,
            deviating: Vec::new(),
            teachings: 0,
        }
    }

    pub fn m_d(&self) -> Vector3<f64> {
        self.m_d
    }

    /// A frame's measurement of the own marker, if it was measured.
    pub fn update(&mut self, own: Option<&StereoObservation>) -> Taught {
        let (Desired::Taught, Some(own)) = (self.mode, own) else {
            return Taught::No;
        };
        let m = own.features();
        if self.taught_from == 0 {
            self.m_d = m;
            self.taught_from = 1;
            self.teachings = 1;
            return Taught::First;
        }
        if self.taught_from < TEACH_FRAMES {
            self.taught_from += 1;
            self.m_d += (m - self.m_d) / self.taught_from as f64;
            return Taught::No;
        }
        if (m - self.m_d).norm() <= RETEACH_PX {
            self.deviating.clear();
            return Taught::No;
        }
        self.deviating.push(m);
        if self.deviating.len() < TEACH_FRAMES {
            return Taught::No;
        }
        let mean = self.deviating.iter().sum::<Vector3<f64>>() / self.deviating.len() as f64;
        let moved_px = (mean - self.m_d).norm();
        self.m_d = mean;
        self.deviating.clear();
        self.teachings += 1;
        Taught::Again { moved_px }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(x1: f64, y: f64, sigma: f64) -> StereoObservation {
        StereoObservation { x1, x2: x1 - sigma, y }
    }

    #[test]
    fn the_model_set_point_never_moves() {
        let model = Vector3::new(-120.0, 0.0, 80.0);
        let mut sp = SetPoint::new(Desired::Model, model);
        assert_eq!(sp.update(Some(&obs(-126.0, 1.0, 84.0))), Taught::No);
        assert_eq!(sp.m_d(), model);
    }

    #[test]
    fn a_taught_set_point_is_the_mean_of_the_first_frames_then_holds() {
        let mut sp = SetPoint::new(Desired::Taught, Vector3::new(-120.0, 0.0, 80.0));
        assert_eq!(sp.update(None), Taught::No, "nothing measured, nothing taught");
        assert_eq!(sp.update(Some(&obs(-126.0, 0.2, 84.0))), Taught::First);
        for k in 1..TEACH_FRAMES {
            let wobble = if k % 2 == 0 { 0.2 } else { -0.2 };
            assert_eq!(sp.update(Some(&obs(-126.0, wobble, 84.0))), Taught::No);
        }
        assert!(
            (sp.m_d() - Vector3::new(-126.0, 0.0, 84.0)).norm() < 1e-12,
            "{}",
            sp.m_d()
        );
        // Later noise, and a few outliers (a passing occlusion), move nothing.
        for _ in 0..TEACH_FRAMES - 1 {
            sp.update(Some(&obs(-120.0, 0.0, 80.0)));
        }
        sp.update(Some(&obs(-126.1, 0.0, 84.0)));
        assert!((sp.m_d() - Vector3::new(-126.0, 0.0, 84.0)).norm() < 1e-12);
        assert_eq!(sp.teachings, 1);
    }

    #[test]
    fn a_lasting_change_of_view_is_taught_again() {
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros());
        for _ in 0..TEACH_FRAMES {
            sp.update(Some(&obs(-120.0, 0.0, 80.0)));
        }
        let mut last = Taught::No;
        for _ in 0..TEACH_FRAMES {
            last = sp.update(Some(&obs(-121.0, 0.0, 80.0)));
        }
        assert_eq!(last, Taught::Again { moved_px: 1.0 });
        assert!((sp.m_d() - Vector3::new(-121.0, 0.0, 80.0)).norm() < 1e-12);
        assert_eq!(sp.teachings, 2);
    }
}
