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
//! measurements over the first [`TEACH_S`] of whole frames: a median,
//! because a neighbour's marker crossing the own one in the image shifts
//! a few centroids by a pixel or more, and a second of frames, because
//! with 1 px of centroid noise the mean of ten frames would itself be
//! 0.3 px off. Until it is taught the follower holds the `model` m_d of
//! its believed rig (a running median from one frame had been 3.6 px off
//! for F2), and it then goes to the taught value over one teaching's
//! frames ([`SetPoint::frames`]), so the switch is no torque step: the
//! model and taught values differ by what the calibration error makes of
//! the rig (tenths of a pixel calibrated, a few pixels at f̂ = 1.05 f),
//! and spread over 100 frames a frame's change of m_d is hundredths of a
//! pixel. It is taught again only when the view has lastingly changed:
//! the medians of two consecutive blocks of [`TEACH_S`] both lie more
//! than [`RETEACH_PX`] from m_d and within [`RETEACH_PX`] of each other
//! (and m_d goes there the same way). A test frame by frame re-taught
//! constantly: at 1 px of noise nearly every frame lies 0.5 px from m_d,
//! and in the rendered `large` scenario passing neighbours held the own
//! centroid 0.6–1.5 px off for tens of frames, re-teaching two followers
//! about twenty times each in 20 s.
//!
//! A frame in which the own marker is partly hidden is not taught from
//! at all: the own marker is fixed to its cameras, so its area only
//! changes when something passes in front of it, and a part hidden drags
//! the centroid (in `large`, F2's marker covering a third of F1's moved
//! F1's centroid 2.7 px; frames hidden less than the matcher's 25 % still
//! moved the median 2.3 px over two seconds). From the first frame a view
//! showing less of the area the believed rig expects than the stereo
//! matcher lets a neighbour show (`MatchParams::min_area_ratio`) is hidden (`Scenario::expected_own_area`; a tolerance that
//! wide because a calibration error moves the expectation: f̂ = 1.05 f
//! makes it 10 % large). While the first teaching gathers its frames, a
//! frame more than [`OWN_AREA_TOLERANCE`] below the largest area seen so
//! far is hidden, and a new largest area drops the frames already held
//! that lie below it (F2 covers F1's marker at 0.96 s in `paper`, inside
//! that first second); once taught, a frame more than
//! [`OWN_AREA_TOLERANCE`] below the taught area is. A first teaching
//! that has not gathered its whole frames after [`TEACH_PATIENCE`]
//! teachings' worth is made up from the least covered ones. The analytic
//! measurement gives no areas: nothing hides its own marker.

use nalgebra::Vector3;

use super::measurement::OwnMarker;
use crate::scenario::Desired;
use crate::vision::stereo_match::MatchParams;

/// Seconds of frames a taught set-point is the median of, and the length
/// of the blocks a lasting change of view is judged on.
pub const TEACH_S: f64 = 1.0;
/// Fewest frames in a teaching, whatever the camera rate.
pub const MIN_TEACH_FRAMES: usize = 10;
/// How far (‖Δm‖, px) the median of a block must lie from m_d to count as
/// a changed view.
pub const RETEACH_PX: f64 = 0.5;
/// How far (relative) either view's own-marker area may lie below the
/// largest of the teaching, then below its taught value, before the frame
/// is taken for a partly hidden marker. Under 8 grey levels of pixel
/// noise the area of the own marker (`paper`, 5 s) scatters by 0.09 %
/// (right view) and 0.15 % (left view), 1σ; a hidden sliver of 1 % of the
/// area at the rim moves the centroid about 0.1 px.
pub const OWN_AREA_TOLERANCE: f64 = 0.01;

/// How many teachings' worth of own-marker frames the first teaching waits
/// for whole frames before it makes up the rest from the least covered
/// ones. Holding the model m_d until taught can park a follower where a
/// neighbour covers its own marker: in `paper` rendered with the believed
/// cameras 3 cm high (ẑ_L = z_L + 3 cm, a model m_d 40 px off) F4 drove to
/// where L3's marker covered its own and held the model for the whole run,
/// 82 mm from its target.
pub const TEACH_PATIENCE: usize = 3;

/// Frames in a teaching at `camera_rate_hz`.
pub fn teach_frames(camera_rate_hz: f64) -> usize {
    ((TEACH_S * camera_rate_hz).round() as usize).max(MIN_TEACH_FRAMES)
}

/// One follower's set-point.
#[derive(Debug, Clone)]
pub(super) struct SetPoint {
    mode: Desired,
    /// What the controller is given now.
    m_d: Vector3<f64>,
    /// Where m_d is going: the model value until taught, then the taught
    /// one.
    target: Vector3<f64>,
    /// The way to `target` in progress: where it started and the frames
    /// gone.
    ramp: Option<(Vector3<f64>, usize)>,
    /// Frames in a teaching ([`teach_frames`]), and in a ramp.
    frames: usize,
    /// The own marker's areas the believed rig expects, left and right.
    expected_area: Option<[f64; 2]>,
    /// Whether the first teaching is complete.
    taught: bool,
    /// The first teaching's measurements of the whole own marker, and of
    /// the covered one, with their areas.
    teaching: Vec<(Vector3<f64>, Option<[f64; 2]>)>,
    covered: Vec<(Vector3<f64>, Option<[f64; 2]>)>,
    /// The largest areas of the first teaching so far.
    peak_area: Option<[f64; 2]>,
    /// The measurements of the block in progress (once taught).
    samples: Vec<Vector3<f64>>,
    /// The median of the last block, if it lay more than [`RETEACH_PX`]
    /// from m_d.
    moved: Option<Vector3<f64>>,
    /// The median areas of the first teaching (the reference a hidden
    /// marker is judged by once taught).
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
    /// The first teaching is complete.
    First,
    /// The first teaching ran out of patience ([`TEACH_PATIENCE`]) with the
    /// own marker covered: taught from its whole frames and the
    /// `covered_frames` least covered ones.
    Covered { covered_frames: usize },
    /// The view had changed: m_d taught again.
    Again { moved_px: f64 },
}

/// Whether `area` lies more than [`OWN_AREA_TOLERANCE`] below `reference`
/// in either view.
fn below(area: [f64; 2], reference: [f64; 2]) -> bool {
    (0..2).any(|k| area[k] < (1.0 - OWN_AREA_TOLERANCE) * reference[k])
}

impl SetPoint {
    /// Holds `model` m_d until taught; `frames` is [`teach_frames`];
    /// `expected_area` the own marker's areas the believed rig expects
    /// (`Scenario::expected_own_area`).
    pub fn new(mode: Desired, model: Vector3<f64>, frames: usize, expected_area: Option<[f64; 2]>) -> Self {
        let frames = frames.max(1);
        Self {
            mode,
            m_d: model,
            target: model,
            ramp: None,
            frames,
            expected_area,
            taught: false,
            teaching: Vec::with_capacity(frames),
            covered: Vec::new(),
            peak_area: None,
            samples: Vec::with_capacity(frames),
            moved: None,
            area_taught: None,
            teachings: 0,
            hidden_frames: 0,
        }
    }

    /// The set-point the controller is given now.
    pub fn m_d(&self) -> Vector3<f64> {
        self.m_d
    }

    /// The value m_d is going to (the taught one once taught).
    pub fn target(&self) -> Vector3<f64> {
        self.target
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
            self.target = exact;
        }
    }

    /// Starts m_d on its way to `to`, taking its first step.
    fn go_to(&mut self, to: Vector3<f64>) {
        self.ramp = Some((self.m_d, 0));
        self.target = to;
        self.step();
    }

    /// One frame further along the ramp.
    fn step(&mut self) {
        let Some((from, gone)) = self.ramp else {
            return;
        };
        let gone = gone + 1;
        if gone >= self.frames {
            self.m_d = self.target;
            self.ramp = None;
        } else {
            self.m_d = from + (self.target - from) * (gone as f64 / self.frames as f64);
            self.ramp = Some((from, gone));
        }
    }

    /// Whether either view of the own marker, showing `area` (px², left
    /// and right), has less of the area the believed rig expects than the
    /// stereo matcher accepts of a neighbour's (`MatchParams::min_area_ratio`).
    fn short_of_expected(&self, area: [f64; 2]) -> bool {
        let min_ratio = MatchParams::default().min_area_ratio;
        self.expected_area
            .is_some_and(|e| (0..2).any(|k| area[k] < min_ratio * e[k]))
    }

    /// A camera frame's measurement of the own marker, if it was measured.
    pub fn update(&mut self, own: Option<&OwnMarker>) -> Taught {
        self.step();
        let (Desired::Taught, Some(own)) = (self.mode, own) else {
            return Taught::No;
        };
        if !self.taught {
            return self.teach(own);
        }
        if let (Some(area), Some(taught)) = (own.area_px, self.area_taught)
            && (self.short_of_expected(area) || below(area, taught))
        {
            self.hidden_frames += 1;
            return Taught::No;
        }
        self.samples.push(own.observation.features());
        if self.samples.len() < self.frames {
            return Taught::No;
        }
        let block = median(&self.samples);
        self.samples.clear();
        if (block - self.target).norm() <= RETEACH_PX {
            self.moved = None;
            return Taught::No;
        }
        match self.moved.replace(block) {
            Some(previous) if (block - previous).norm() <= RETEACH_PX => {
                let moved_px = (block - self.target).norm();
                self.go_to(block);
                self.moved = None;
                self.teachings += 1;
                Taught::Again { moved_px }
            }
            _ => Taught::No,
        }
    }

    /// A frame of the first teaching.
    fn teach(&mut self, own: &OwnMarker) -> Taught {
        let sample = (own.observation.features(), own.area_px);
        let mut whole = true;
        if let Some(area) = own.area_px {
            let peak = self.peak_area.map_or(area, |p| [p[0].max(area[0]), p[1].max(area[1])]);
            if self.short_of_expected(area) || below(area, peak) {
                whole = false;
            } else if self.peak_area != Some(peak) {
                let (kept, dropped): (Vec<_>, Vec<_>) = self
                    .teaching
                    .drain(..)
                    .partition(|(_, a)| a.is_none_or(|a| !below(a, peak)));
                self.teaching = kept;
                self.hidden_frames += dropped.len();
                self.covered.extend(dropped);
                self.peak_area = Some(peak);
            }
        }
        if whole {
            self.teaching.push(sample);
        } else {
            self.hidden_frames += 1;
            self.covered.push(sample);
        }
        let taught = if self.teaching.len() >= self.frames {
            Taught::First
        } else if self.teaching.len() + self.covered.len() >= TEACH_PATIENCE * self.frames {
            // Covered for most of the patience: the least covered frames
            // make up the teaching rather than the model being held on.
            let peak = self.peak_area.unwrap_or([1.0; 2]);
            let shown = |a: &Option<[f64; 2]>| a.map_or(1.0, |a| (a[0] / peak[0]).min(a[1] / peak[1]));
            self.covered.sort_by(|x, y| shown(&y.1).total_cmp(&shown(&x.1)));
            let missing = self.frames - self.teaching.len();
            let covered_frames = missing.min(self.covered.len());
            let least_covered: Vec<_> = self.covered.drain(..covered_frames).collect();
            self.teaching.extend(least_covered);
            Taught::Covered { covered_frames }
        } else {
            return Taught::No;
        };
        let samples: Vec<Vector3<f64>> = self.teaching.iter().map(|(m, _)| *m).collect();
        let areas: Vec<[f64; 2]> = self.teaching.iter().filter_map(|(_, a)| *a).collect();
        if !areas.is_empty() {
            let view = |k: usize| median_of(&mut areas.iter().map(|a| a[k]).collect::<Vec<_>>());
            self.area_taught = Some([view(0), view(1)]);
        }
        self.teaching = Vec::new();
        self.covered = Vec::new();
        self.taught = true;
        self.teachings = 1;
        self.go_to(median(&samples));
        taught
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
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), FRAMES, None);
        for _ in 0..2 * FRAMES {
            sp.update(Some(&obs(at.0, at.1, at.2)));
        }
        assert_eq!(sp.m_d(), Vector3::new(at.0, at.1, at.2));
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
        let mut sp = SetPoint::new(Desired::Model, model, FRAMES, None);
        assert_eq!(sp.update(Some(&obs(-126.0, 1.0, 84.0))), Taught::No);
        assert_eq!(sp.m_d(), model);
    }

    /// Updates `sp` with `own` `n` times; the largest change of m_d in a
    /// frame, and the events.
    fn feed(sp: &mut SetPoint, own: &OwnMarker, n: usize) -> (f64, Vec<Taught>) {
        let mut largest: f64 = 0.0;
        let mut events = Vec::new();
        for _ in 0..n {
            let before = sp.m_d();
            let t = sp.update(Some(own));
            largest = largest.max((sp.m_d() - before).norm());
            if t != Taught::No {
                events.push(t);
            }
        }
        (largest, events)
    }

    #[test]
    fn until_taught_the_model_is_held_and_the_taught_value_is_reached_over_a_teaching() {
        let model = Vector3::new(-120.0, 0.0, 80.0);
        let mut sp = SetPoint::new(Desired::Taught, model, FRAMES, None);
        assert_eq!(sp.update(None), Taught::No, "nothing measured, nothing taught");
        let seen = obs(-126.0, 0.2, 84.0);
        let (largest, events) = feed(&mut sp, &seen, FRAMES - 1);
        assert!(
            events.is_empty() && largest == 0.0,
            "the model is held: {events:?}, {largest}"
        );
        assert_eq!(sp.m_d(), model);
        assert_eq!(sp.update(Some(&seen)), Taught::First, "the hundredth frame teaches");
        let taught = Vector3::new(-126.0, 0.2, 84.0);
        assert!((sp.target() - taught).norm() < 1e-12);
        let step = (taught - model).norm() / FRAMES as f64;
        assert!(((sp.m_d() - model).norm() - step).abs() < 1e-12, "one step taken");
        let (largest, events) = feed(&mut sp, &seen, FRAMES - 1);
        assert!(events.is_empty());
        assert!(
            largest <= step + 1e-12,
            "a frame's change {largest} px against the step {step} px"
        );
        assert_eq!(sp.m_d(), taught, "reached after one teaching's frames");
    }

    #[test]
    fn a_taught_set_point_is_the_median_of_the_first_second_then_holds() {
        let mut sp = SetPoint::new(Desired::Taught, Vector3::new(-120.0, 0.0, 80.0), FRAMES, None);
        for k in 0..FRAMES {
            // A wobble, and a tenth of the frames shifted 1.5 px by a
            // neighbour's marker crossing the own one.
            let wobble = if k % 2 == 0 { 0.2 } else { -0.2 };
            let shift = if k % 10 == 5 { 1.5 } else { 0.0 };
            let t = sp.update(Some(&obs(-126.0 + shift, wobble, 84.0)));
            assert_eq!(t == Taught::First, k == FRAMES - 1);
        }
        assert!(
            (sp.target() - Vector3::new(-126.0, 0.0, 84.0)).norm() < 1e-12,
            "{}",
            sp.target()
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
    fn an_own_marker_hidden_from_the_first_frame_teaches_nothing() {
        let expected = Some([400.0, 400.0]);
        let model = Vector3::new(-121.0, 0.0, 81.0);
        let mut sp = SetPoint::new(Desired::Taught, model, FRAMES, expected);
        // Half a second with a third of the left view covered: the
        // centroid 3 px off.
        let (_, events) = feed(&mut sp, &seen(-117.0, 0.0, 77.0, Some([260.0, 400.0])), 50);
        assert!(events.is_empty());
        assert_eq!(sp.hidden_frames, 50);
        assert_eq!(sp.m_d(), model);
        let (_, events) = feed(&mut sp, &seen(-120.0, 0.0, 80.0, Some([402.0, 401.0])), 2 * FRAMES);
        assert_eq!(events, vec![Taught::First]);
        assert_eq!(
            sp.m_d(),
            Vector3::new(-120.0, 0.0, 80.0),
            "taught from whole frames alone"
        );
    }

    #[test]
    fn frames_of_the_first_teaching_below_its_largest_area_are_dropped_even_afterwards() {
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), FRAMES, Some([400.0, 400.0]));
        // A sliver hidden from the start (within the expected area's 25 %),
        // then the whole marker: the first frames are dropped when it
        // shows.
        feed(&mut sp, &seen(-119.0, 0.0, 79.0, Some([385.0, 400.0])), 30);
        assert_eq!(sp.hidden_frames, 0, "not yet known to be hidden");
        feed(&mut sp, &seen(-120.0, 0.0, 80.0, Some([400.0, 400.0])), FRAMES - 10);
        assert_eq!(sp.hidden_frames, 30, "dropped when the larger area showed");
        // A neighbour covering 5 % of the right view late in the second.
        let (_, events) = feed(&mut sp, &seen(-118.0, 0.0, 82.0, Some([400.0, 380.0])), 20);
        assert!(events.is_empty());
        let (_, events) = feed(&mut sp, &seen(-120.0, 0.0, 80.0, Some([400.0, 400.0])), 10);
        assert_eq!(events, vec![Taught::First]);
        assert_eq!(sp.hidden_frames, 50);
        assert_eq!(sp.target(), Vector3::new(-120.0, 0.0, 80.0));
    }

    #[test]
    fn an_own_marker_covered_past_the_patience_is_taught_from_its_least_covered_frames() {
        let model = Vector3::new(-160.0, 0.0, 80.0);
        let mut sp = SetPoint::new(Desired::Taught, model, FRAMES, Some([400.0, 400.0]));
        // Whole for 20 frames, then covered: a tenth of the left view for
        // 130 frames, a fifth for the rest.
        feed(&mut sp, &seen(-120.0, 0.0, 80.0, Some([400.0, 400.0])), 20);
        feed(&mut sp, &seen(-119.0, 0.0, 79.0, Some([360.0, 400.0])), 130);
        let (_, events) = feed(&mut sp, &seen(-118.0, 0.0, 78.0, Some([320.0, 400.0])), 149);
        assert!(events.is_empty(), "the model is held until the patience is spent");
        assert_eq!(sp.m_d(), model);
        let (_, events) = feed(&mut sp, &seen(-118.0, 0.0, 78.0, Some([320.0, 400.0])), 1);
        assert_eq!(events, vec![Taught::Covered { covered_frames: 80 }]);
        // The 20 whole frames and the 80 least covered (a tenth hidden).
        assert_eq!(sp.target(), Vector3::new(-119.0, 0.0, 79.0));
        // Once taught, frames as covered as those taught from are taught
        // from; the ones more covered are not.
        let hidden = sp.hidden_frames;
        feed(&mut sp, &seen(-119.0, 0.0, 79.0, Some([360.0, 400.0])), 10);
        feed(&mut sp, &seen(-118.0, 0.0, 78.0, Some([320.0, 400.0])), 10);
        assert_eq!(sp.hidden_frames, hidden + 10);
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
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), FRAMES, None);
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
        let (largest, _) = feed(&mut sp, &obs(-121.0, 0.0, 80.0), FRAMES);
        assert!(largest <= 1.0 / FRAMES as f64 + 1e-12, "{largest} px in a frame");
        assert!((sp.m_d() - Vector3::new(-121.0, 0.0, 80.0)).norm() < 1e-12);
        assert_eq!(sp.teachings, 2);
    }

    #[test]
    fn frames_with_the_own_marker_partly_hidden_teach_nothing() {
        let full = Some([370.0, 400.0]);
        let mut sp = SetPoint::new(Desired::Taught, Vector3::zeros(), 100, None);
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
