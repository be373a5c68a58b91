//! The desired features m_d of one follower (`[controller] desired`).
//!
//! `model`: m_d = (f̂ (h − z_L)/Z_d, 0, f̂ B̂/Z_d), computed from the rig's
//! dimensions with the controller's calibration — so a calibration error
//! is a set-point error (with f̂ = 1.05 f the followers ended 37–58 mm
//! from their targets while the image error looked converged).
//!
//! `true`: m_d is the exact image of the own marker through the true
//! cameras at every frame ([`crate::world::WorldSnapshot::true_desired_features`]),
//! the set-point with no measurement in it (for ablations).
//!
//! `taught` (the default): m_d is the follower's own marker as its own
//! cameras measure it, which is exactly where the target point must
//! appear for the tip to be on it. Triangulating, averaging and
//! reprojecting the neighbours (6)–(7) is invariant to f̂ and B̂ in pixel
//! space, so with a taught m_d the equilibrium puts the tip on the target
//! whatever the calibration.
//!
//! The set-point is the component-wise median of the own marker's
//! measurements over the first [`TEACH_S`] of frames (refined frame by
//! frame, so there is one from the first measurement): a median, because
//! a neighbour's marker crossing the own one in the image shifts a few
//! centroids by a pixel or more, and a second of frames, because with
//! 1 px of centroid noise the mean of ten frames would itself be 0.3 px
//! off. It is taught again only when the view has lastingly changed: the
//! medians of two consecutive blocks of [`TEACH_S`] both lie more than
//! [`RETEACH_PX`] from m_d and within [`RETEACH_PX`] of each other. A
//! test frame by frame re-taught constantly: at 1 px of noise nearly
//! every frame lies 0.5 px from m_d, and in the rendered `large` scenario
//! passing neighbours held the own centroid 0.6–1.5 px off for tens of
//! frames, re-teaching two followers about twenty times each in 20 s.
//!
//! A frame in which the own marker shows less area than when it was
//! taught is not taught from at all: the own marker is fixed to its
//! cameras, so its area only changes when something passes in front of it,
//! and a part hidden drags the centroid (in `large`, F2's marker covering
//! a third of F1's moved F1's centroid 2.7 px; frames hidden less than the
//! matcher's 25 % still moved the median 2.3 px over two seconds).

use nalgebra::Vector3;

use super::measurement::OwnMarker;
use crate::scenario::Desired;

/// Seconds of frames a taught set-point is the median of, and the length
/// of the blocks a lasting change of view is judged on.
pub const TEACH_S: f64 = 1.0;
/// Fewest frames in a teaching, whatever the camera rate.
pub const MIN_TEACH_FRAMES: usize = 10;
/// How far (‖Δm‖, px) the median of a block must lie from m_d to count as
/// a changed view.
pub const RETEACH_PX: f64 = 0.5;
/// How far (relative) either view's own-marker area may lie from its taught
/// value before the frame is taken for a partly hidden marker. Under 8 grey
/// levels of pixel noise the area of the own marker (`paper`, 5 s)
/// scatters by 0.09 % (right view) and 0.15 % (left view), 1σ; a hidden
/// sliver of 1 % of the area at the rim moves the centroid about 0.1 px.
pub const OWN_AREA_TOLERANCE: f64 = 0.01;

/// Frames in a teaching at `camera_rate_hz`.
pub fn teach_frames(camera_rate_hz: f64) -> usize {
    ((TEACH_S * camera_rate_hz).round() as usize).max(MIN_TEACH_FRAMES)
}

/// One follower's set-point.
#[derive(Debug, Clone)]
pub(super) struct SetPoint {
    mode: Desired,
    m_d: Vector3<f64>,
    /// Frames in a teaching ([`teach_frames`]).
    frames: usize,
    /// Whether the first teaching is complete.
    taught: bool,
    /// The measurements of the teaching or block in progress.
    samples: Vec<Vector3<f64>>,
    /// The median of the last block, if it lay more than [`RETEACH_PX`]
    /// from m_d.
    moved: Option<Vector3<f64>>,
    /// The own marker's left and right areas during the first teaching,
    /// then their median (the reference a hidden marker is judged by).
    areas: Vec<[f64; 2]>,
    area_taught: Option<[f64; 2]>,
    /// How many times m_d was taught (the first teaching included).
    pub teachings: usize,
    /// Frames not taught from because the own marker was partly hidden.
    pub hidden_frames: usize,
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
    /// measurement of the own marker. `frames` is [`teach_frames`].
    pub fn new(mode: Desired, model: Vector3<f64>, frames: usize) -> Self {
        Self {
            mode,
            m_d: model,
            frames: frames.max(1),
            taught: false,
            samples: Vec::with_capacity(frames),
            moved: None,
            areas: Vec::new(),
            area_taught: None,
            teachings: 0,
            hidden_frames: 0,
        }
    }

    pub fn m_d(&self) -> Vector3<f64> {
        self.m_d
    }

    /// Frames in a teaching.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// A frame's exact features of the own marker: m_d with `desired =
    /// "true"` (nothing for the other modes).
    pub fn set_true(&mut self, exact: Vector3<f64>) {
        if self.mode == Desired::True {
            self.m_d = exact;
        }
    }

    /// A frame's measurement of the own marker, if it was measured.
    pub fn update(&mut self, own: Option<&OwnMarker>) -> Taught {
        let (Desired::Taught, Some(own)) = (self.mode, own) else {
            return Taught::No;
        };
        if let (Some(area), Some(taught)) = (own.area_px, self.area_taught) {
            let hidden = (0..2).any(|k| area[k] < (1.0 - OWN_AREA_TOLERANCE) * taught[k]);
            if hidden {
                self.hidden_frames += 1;
                return Taught::No;
            }
        }
        self.samples.push(own.observation.features());
        if !self.taught {
            self.m_d = median(&self.samples);
            if let Some(area) = own.area_px {
                self.areas.push(area);
            }
            let first = self.samples.len() == 1;
            if self.samples.len() == self.frames {
                self.taught = true;
                self.samples.clear();
                if !self.areas.is_empty() {
                    let view = |k: usize| median_of(&mut self.areas.iter().map(|a| a[k]).collect::<Vec<_>>());
                    self.area_taught = Some([view(0), view(1)]);
                }
            }
            if first {
                self.teachings = 1;
                return Taught::First;
            }
            return Taught::No;
        }
        if self.samples.len() < self.frames {
            return Taught::No;
        }
        let block = median(&self.samples);
        self.samples.clear();
        if (block - self.m_d).norm() <= RETEACH_PX {
            self.moved = None;
            return Taught::No;
        }
        match self.moved.replace(block) {
            Some(previous) if (block - previous).norm() <= RETEACH_PX => {
                let moved_px = (block - self.m_d).norm();
                self.m_d = block;
                self.moved = None;
                self.teachings += 1;
                Taught::Again { moved_px }
            }
            _ => Taught::No,
        }
    }
}

/// The median of `values` (the mean of the middle two for an even count),
/// sorting them.
fn median_of(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// The component-wise median.
fn median(samples: &[Vector3<f64>]) -> Vector3<f64> {
    let mut column: Vec<f64> = Vec::with_capacity(samples.len());
    Vector3::from_fn(|k, _| {
        column.clear();
        column.extend(samples.iter().map(|s| s[k]));
        median_of(&mut column)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::stereo::StereoObservation;

    const FRAMES: usize = 100;

    fn obs(x1: f64, y: f64, sigma: f64) -> OwnMarker {
        seen(x1, y, sigma, None)
    }

    fn seen(x1: f64, y: f64, sigma: f64, area_px: Option<[f64; 2]>) -> OwnMarker {
        OwnMarker {
            observation: StereoObservation { x1, x2: x1 - sigma, y },
            area_px,
        }
    }

    fn taught(at: (f64, f64, f64)) -> SetPoint {
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), FRAMES);
        for _ in 0..FRAMES {
            sp.update(Some(&obs(at.0, at.1, at.2)));
        }
        sp
    }

    #[test]
    fn frames_in_a_teaching_follow_the_camera_rate() {
        assert_eq!(teach_frames(100.0), 100);
        assert_eq!(teach_frames(30.0), 30);
        assert_eq!(teach_frames(2.0), MIN_TEACH_FRAMES);
    }

    #[test]
    fn the_model_set_point_never_moves() {
        let model = Vector3::new(-120.0, 0.0, 80.0);
        let mut sp = SetPoint::new(Desired::Model, model, FRAMES);
        assert_eq!(sp.update(Some(&obs(-126.0, 1.0, 84.0))), Taught::No);
        assert_eq!(sp.m_d(), model);
    }

    #[test]
    fn a_taught_set_point_is_the_median_of_the_first_second_then_holds() {
        let mut sp = SetPoint::new(Desired::Taught, Vector3::new(-120.0, 0.0, 80.0), FRAMES);
        assert_eq!(sp.update(None), Taught::No, "nothing measured, nothing taught");
        assert_eq!(sp.update(Some(&obs(-126.0, 0.2, 84.0))), Taught::First);
        assert!((sp.m_d() - Vector3::new(-126.0, 0.2, 84.0)).norm() < 1e-12);
        for k in 1..FRAMES {
            // A wobble, and a tenth of the frames shifted 1.5 px by a
            // neighbour's marker crossing the own one.
            let wobble = if k % 2 == 0 { 0.2 } else { -0.2 };
            let shift = if k % 10 == 5 { 1.5 } else { 0.0 };
            assert_eq!(sp.update(Some(&obs(-126.0 + shift, wobble, 84.0))), Taught::No);
        }
        assert!(
            (sp.m_d() - Vector3::new(-126.0, 0.0, 84.0)).norm() < 1e-12,
            "{}",
            sp.m_d()
        );
        // A block far off once (a neighbour parked on the own marker for a
        // second) moves nothing, nor does anything within 0.5 px.
        for _ in 0..FRAMES {
            assert_eq!(sp.update(Some(&obs(-124.0, 0.0, 84.0))), Taught::No);
        }
        for _ in 0..3 * FRAMES {
            assert_eq!(sp.update(Some(&obs(-126.4, 0.0, 84.0))), Taught::No);
        }
        assert!((sp.m_d() - Vector3::new(-126.0, 0.0, 84.0)).norm() < 1e-12);
        assert_eq!(sp.teachings, 1);
    }

    #[test]
    fn noise_alone_never_reteaches() {
        // 1 px of noise in every feature: nearly every frame is 0.5 px
        // from m_d, the medians of blocks are not.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut noise = || {
            // Sum of uniforms: roughly normal with unit variance.
            (0..12)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        };
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), FRAMES);
        for _ in 0..60 * FRAMES {
            let x1 = -126.0 + noise();
            let x2 = x1 - 84.0 + noise();
            sp.update(Some(&OwnMarker {
                observation: StereoObservation { x1, x2, y: noise() },
                area_px: None,
            }));
        }
        assert_eq!(sp.teachings, 1);
        assert!(
            (sp.m_d() - Vector3::new(-126.0, 0.0, 84.0)).norm() < 0.3,
            "{}",
            sp.m_d()
        );
    }

    #[test]
    fn a_lasting_change_of_view_is_taught_again() {
        let mut sp = taught((-120.0, 0.0, 80.0));
        let mut events = Vec::new();
        for _ in 0..2 * FRAMES {
            let t = sp.update(Some(&obs(-121.0, 0.0, 80.0)));
            if t != Taught::No {
                events.push(t);
            }
        }
        assert_eq!(events, vec![Taught::Again { moved_px: 1.0 }]);
        assert!((sp.m_d() - Vector3::new(-121.0, 0.0, 80.0)).norm() < 1e-12);
        assert_eq!(sp.teachings, 2);
    }

    #[test]
    fn frames_with_the_own_marker_partly_hidden_teach_nothing() {
        let full = Some([370.0, 400.0]);
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), 100);
        for _ in 0..100 {
            sp.update(Some(&seen(-120.0, 0.0, 80.0, full)));
        }
        // Three seconds of a neighbour's marker across the right image: the
        // centroid drags 2 px and the area drops 5 %; the set-point holds.
        for _ in 0..300 {
            let t = sp.update(Some(&seen(-118.0, 0.0, 82.0, Some([370.0, 380.0]))));
            assert_eq!(t, Taught::No);
        }
        assert_eq!(sp.hidden_frames, 300);
        assert!((sp.m_d() - Vector3::new(-120.0, 0.0, 80.0)).norm() < 1e-12);
        // The area scatters a little under pixel noise: that is no occlusion.
        for k in 0..300 {
            let wobble = if k % 2 == 0 { 0.996 } else { 1.004 };
            sp.update(Some(&seen(-120.0, 0.0, 80.0, Some([370.0 * wobble, 400.0]))));
        }
        assert_eq!(sp.hidden_frames, 300);
        assert_eq!(sp.teachings, 1);
    }
}
