//! Region-of-interest tracking (`[render] roi`): which pixels of each view
//! a camera frame renders, reads back and extracts.
//!
//! As a high-speed vision system reads out windows around the targets it
//! tracks, a view is rendered as windows around the markers it must
//! measure (the follower's neighbours and its own marker) once all of them
//! were found in the frame before; whole where that is not so, on the
//! first frame, on frames whose images an output keeps and every
//! `roi_full_every`-th frame. A windowed view is rendered again whole the
//! same frame when its windows do not settle a marker: not found in its
//! window, or a pixel of its colour on a window's inner edge (it may go on
//! outside). The measurement is then exactly the whole view's (the
//! extractor works in the whole image's coordinates and order, and a
//! scissor leaves the pixels inside it unchanged; with the pixels measured
//! as rendered through a pinhole, only what the markers may cover is drawn
//! as in the whole view, the rest of the windows left grey:
//! [`crate::render::WindowFidelity::Markers`]).
//!
//! A view measured whole that no output keeps, with the pixels measured
//! as rendered through a pinhole, is itself rendered as windows: around
//! every marker the scene draws ([`marker_windows`]), outside which the
//! whole view is exactly grey.
//!
//! The window of a marker is its last labelled box moved by its image
//! velocity (from its last two measurements) over the time since, grown by
//! the refinement border plus one pixel (so that no pixel of a settled
//! blob lies on the window's edge) and by a margin for what the
//! constant-velocity prediction can miss. The prediction moves the blob by
//! `û h` (û its measured image velocity) and the truth moves it at most
//! `ṡ h` in `h` seconds when the image speed stays below `ṡ`, so along
//! each axis the miss is at most `ṡ h + |û h|` (`+ ṡ` times the exposure
//! with motion blur, whose sub-frames reach back that far), with `ṡ`
//! bounded from the speeds of the observing camera and of the marker
//! (docs/design.md §9):
//!
//! `ṡ ≤ f (|v_cam| + |v_marker|) T(X, Y) / Z + f |ω_cam| R(X, Y)`,
//!
//! the point's interaction matrix for a camera whose x axis is the world
//! vertical, moving in the horizontal plane and turning about the vertical
//! (every camera on a planar arm): T = √(½ (1 + X² + Y² + √((1 + X² + Y²)²
//! − 4 X²))) and R = √(X² Y² + (1 + Y²)²) at X, Y the largest normalised
//! |x|, |y| of the image's corners; Z the marker's depth (from its blob's
//! area), v_cam ≤ |q̇₁| (l₁ + |c − elbow|) + |q̇₂| |c − elbow| and ω_cam =
//! q̇₁ + q̇₂ for the camera at c. The speeds are the peaks since the marker
//! was measured ([`crate::world::PeakSpeeds`]: a follower's over the
//! control steps, a leader's from its trajectory), so that ṡ holds over
//! the whole interval, not only at the frames.
//!
//! As a last check the true scene (what the renderer draws) must agree:
//! a tracked marker whose true image is not inside its window sends its
//! view whole too. Where the marker was seen whole that is a miss the
//! tracker's own checks let through, counted apart (`guard_views`; every
//! test asserts none);
//! where it was seen in part (occluded, or clipped by the image's edge)
//! its hidden part could lie anywhere in its ellipse, and the whole view
//! settles it.

use std::collections::VecDeque;

use nalgebra::Vector3;

use crate::model::kinematics::elbow;
use crate::render::moments::MIN_FILL;
use crate::render::{MarkerReach, WindowFidelity, marker_reach, rolling_marker_reach};
use crate::scenario::Scenario;
use crate::sim::RoiCounts;
use crate::vision::camera::{SphereImage, sphere_image};
use crate::vision::extract::{Blob, Extracted};
use crate::vision::image::{Rect, merge_touching, pixels_centred_in};
use crate::vision::lens::{Distortion, distorted_box, undistort_pixel};
use crate::vision::rolling::rolling_centre;
use crate::world::{PeakSpeeds, WorldSnapshot};

/// Pixels a window extends past the predicted labelled box besides the
/// margin: the extractor's refinement border (2 px), one for the marker's
/// rim of coverage too low to be labelled (its pixels still enter the
/// refinement), and one more so that a settled blob has no pixel on the
/// window's edge.
const BORDER: i64 = 4;

/// The extractor's refinement border, px.
const REFINE_PAD: f64 = 2.0;

/// Share of its true ellipse's area from which a blob counts as the whole
/// marker (an unoccluded blob's area is the exact coverage, within a
/// fraction of a percent).
const WHOLE_AREA: f64 = 0.97;

/// What the true scene says of a windowed view's markers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Truth {
    /// Every marker's true image lies inside a window.
    Inside,
    /// A marker seen in part reaches past its window: the view is
    /// rendered whole, its hidden part could lie outside.
    Partial,
    /// A marker seen whole reaches past its window: a miss the tracker's
    /// checks let through.
    Missed,
}

/// One marker as one view last measured it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Track {
    /// Labelled box, inclusive.
    bbox: [u32; 4],
    centroid: [f64; 2],
    /// When it was measured, s.
    t: f64,
    /// Image velocity from the last two measurements, px/s (zero after
    /// the first).
    velocity: [f64; 2],
    /// Depth of the marker estimated from the blob's area, m.
    depth: f64,
}

/// How a frame renders one view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coverage {
    /// Every pixel.
    Whole,
    /// Measured as a whole view, rendered as windows around every marker
    /// the scene draws in it ([`marker_windows`]): outside them the whole
    /// view's pixels are exactly grey, which the extractor labels nothing
    /// in.
    Markers,
    /// Windows around the tracked markers (none: not rendered).
    Tracked,
}

/// What one frame renders of each view.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Per view: the rectangles to render (one of the whole view when it
    /// is rendered whole).
    pub windows: Vec<Vec<Rect>>,
    /// Per view: how it is rendered.
    pub coverage: Vec<Coverage>,
}

/// The tracker: per view and robot the last measurement, and the counts
/// of what was rendered.
pub struct RoiTracker {
    enabled: bool,
    full_every: usize,
    width: u32,
    height: u32,
    /// Per view: the robots it must measure.
    expected: Vec<Vec<usize>>,
    tracks: Vec<Vec<Option<Track>>>,
    /// Windows for the GPU extraction: grown further, see
    /// [`RoiTracker::new`].
    for_moments: bool,
    /// [`image_extent`] of the scenario's camera.
    extent: [f64; 2],
    /// The true lenses (left, right), where the cameras have them ...
    lens: Option<[Distortion; 2]>,
    /// ... and the most they stretch an image motion ([`lens_gain`]; 1
    /// without).
    lens_gain: f64,
    /// Per frame planned and not yet past every track: its time and each
    /// robot's peak speeds since the frame before, oldest first.
    peaks: VecDeque<(f64, Vec<PeakSpeeds>)>,
    /// Test hook: a robot whose marker the speed bound takes to stand still.
    pub(super) still: Option<usize>,
    counts: RoiCounts,
}

impl RoiTracker {
    /// `for_moments`: the GPU extraction reads the windows. It takes a
    /// colour's box over every pixel of that colour it sees, and a speck
    /// of the colour (where two other markers blend) at a distance δ past
    /// a blob of extent d along an axis still passes for compact while
    /// δ ≤ (1/MIN_FILL − 1) d: windows then reach that much further, so
    /// that such a speck is seen in the windows as in the whole view.
    pub fn new(scenario: &Scenario, for_moments: bool) -> Self {
        let followers = scenario.followers().len();
        let expected = (0..2 * followers)
            .map(|view| {
                let i = view / 2;
                let mut robots: Vec<usize> = scenario.graph().neighbours(i).map(|(j, _)| j).collect();
                robots.push(i);
                robots.sort_unstable();
                robots.dedup();
                robots
            })
            .collect();
        let intr = scenario.intrinsics();
        Self {
            enabled: scenario.render().roi,
            full_every: scenario.render().roi_full_every as usize,
            width: intr.width,
            height: intr.height,
            expected,
            tracks: vec![vec![None; scenario.robot_count()]; 2 * followers],
            for_moments,
            extent: image_extent(scenario),
            lens: scenario.lens().iter().any(|d| !d.is_none()).then_some(*scenario.lens()),
            lens_gain: lens_gain(scenario),
            peaks: VecDeque::new(),
            still: None,
            counts: RoiCounts::default(),
        }
    }

    pub fn counts(&self) -> Option<RoiCounts> {
        self.enabled.then_some(self.counts)
    }

    /// The windows frame `index` (of the world `world`) renders; `whole`:
    /// an output keeps its images.
    pub fn plan(&mut self, scenario: &Scenario, world: &WorldSnapshot, index: usize, whole: bool) -> Plan {
        let views = self.expected.len();
        let full = Rect::full(self.width, self.height);
        if self.enabled {
            self.peaks
                .push_back((world.t, world.robots.iter().map(|r| r.peak).collect()));
        }
        let frame_whole = !self.enabled || whole || index.is_multiple_of(self.full_every);
        let mut plan = Plan {
            windows: Vec::with_capacity(views),
            coverage: Vec::with_capacity(views),
        };
        for view in 0..views {
            let tracked = if frame_whole {
                None
            } else {
                self.windows_of(scenario, world, view)
            };
            let (windows, coverage) = match tracked {
                Some(w) => {
                    self.counts.windowed_views += 1;
                    self.counts.windowed_pixels += w.iter().map(Rect::area).sum::<u64>();
                    (w, Coverage::Tracked)
                }
                None => {
                    // Where only the markers' pixels are measured, through
                    // a pinhole (marker_reach bounds no lens image).
                    let markers = (self.enabled
                        && !whole
                        && self.lens.is_none()
                        && super::window_fidelity(scenario) == WindowFidelity::Markers)
                        .then(|| marker_windows(scenario, world, view))
                        .flatten();
                    if self.enabled {
                        self.counts.full_views += 1;
                        self.counts.full_views_as_windows += markers.is_some() as u64;
                    }
                    match markers {
                        Some(w) => (w, Coverage::Markers),
                        None => (vec![full], Coverage::Whole),
                    }
                }
            };
            plan.windows.push(windows);
            plan.coverage.push(coverage);
        }
        plan
    }

    /// The windows of one view, or `None` where a marker it must measure
    /// has no track.
    fn windows_of(&self, scenario: &Scenario, world: &WorldSnapshot, view: usize) -> Option<Vec<Rect>> {
        // Rows read away from the stamp: a blurred frame reaches back its
        // exposure, and a rolling shutter's rows ±(H − 1)/2 line times
        // either side of it (the track's frame and this one each).
        let exposure = if scenario.noise().blurs() {
            scenario.noise().exposure_s
        } else {
            0.0
        } + scenario
            .rolling_shutter()
            .map_or(0.0, |s| s.line_time_s * (self.height as f64 - 1.0));
        let mut rects = Vec::with_capacity(self.expected[view].len());
        for &j in &self.expected[view] {
            let track = self.tracks[view][j].as_ref()?;
            let h = (world.t - track.t).max(0.0);
            // The peak speeds over the frames since the track's, this one
            // (planned last) included.
            let peak = |r: usize| {
                self.peaks
                    .iter()
                    .filter(|(t, _)| *t > track.t)
                    .fold(PeakSpeeds::default(), |p, (_, peaks)| p.max(peaks[r]))
            };
            let speed = self.lens_gain
                * image_speed_bound(
                    scenario,
                    world,
                    view,
                    &peak(view / 2),
                    &if self.still == Some(j) {
                        PeakSpeeds::default()
                    } else {
                        peak(j)
                    },
                    track.depth,
                    self.extent,
                );
            // Both bounded by the image's size (a window cannot reach past
            // it anyway), so that no sum below can overflow.
            let reach = (self.width + self.height) as f64;
            let shift = track.velocity.map(|v| (v * h).clamp(-reach, reach));
            let b = track.bbox.map(|x| x as f64);
            let speck = |extent: f64| {
                if self.for_moments {
                    ((1.0 / MIN_FILL - 1.0) * extent).ceil() as i64 + 1
                } else {
                    0
                }
            };
            // Per axis, the truth's move bound and the prediction's own.
            let margin = |k: usize| (speed * (h + exposure) + shift[k].abs()).ceil().min(reach) as i64 + BORDER;
            let (mx, my) = (
                margin(0) + speck(b[2] - b[0] + 1.0),
                margin(1) + speck(b[3] - b[1] + 1.0),
            );
            rects.push(window_around(track.bbox, shift, [mx, my], self.width, self.height));
        }
        Some(merge_touching(rects))
    }

    /// The views of a frame whose windows did not settle every marker
    /// they must measure (`extracted`: per view, what its windows gave),
    /// to be rendered whole. Counts them.
    pub fn unsettled(
        &mut self,
        scenario: &Scenario,
        world: &WorldSnapshot,
        plan: &Plan,
        extracted: &[Extracted],
    ) -> Vec<usize> {
        let mut views = Vec::new();
        for (view, e) in extracted.iter().enumerate() {
            match plan.coverage[view] {
                Coverage::Whole => continue,
                Coverage::Markers => {
                    // A colour on a window's inner edge: a marker drew
                    // past its reach. Never seen; the whole view settles it.
                    if !e.cut.is_empty() {
                        self.counts.fallback_views += 1;
                        self.counts.guard_views += 1;
                        views.push(view);
                    }
                    continue;
                }
                Coverage::Tracked => {}
            }
            let measured_miss = self.expected[view]
                .iter()
                .any(|j| e.cut.contains(j) || !e.blobs.iter().any(|b| b.robot == *j));
            let truth = if measured_miss {
                Truth::Inside
            } else {
                self.truth_of(scenario, world, view, &plan.windows[view], &e.blobs)
            };
            if measured_miss || truth != Truth::Inside {
                self.counts.fallback_views += 1;
                self.counts.guard_views += (truth == Truth::Missed) as u64;
                views.push(view);
            }
        }
        views
    }

    /// Whether the true image of every marker the view must measure lies,
    /// with the refinement border, inside one of `windows` (the part of it
    /// inside the image), given the view's `blobs`.
    fn truth_of(
        &self,
        scenario: &Scenario,
        world: &WorldSnapshot,
        view: usize,
        windows: &[Rect],
        blobs: &[Blob],
    ) -> Truth {
        let intr = scenario.intrinsics();
        let radius = scenario.marker().radius;
        let pose = camera_of(scenario, world, view);
        let markers = world.markers();
        let lens = self.lens.as_ref().map(|l| &l[view % 2]);
        // The box of the pixels the image of a sphere at `x` touches.
        let image_box = |img: &SphereImage| match lens {
            // Through a lens: the box of the ellipse's image, from points
            // of its boundary (half a pixel more for the bend between
            // them); 64 points: ~2 px apart on a 20 px marker.
            Some(lens) => {
                let b = distorted_box(intr, lens, img.boundary(64));
                [b[0] - 1.05, b[1] - 1.05, b[2] + 1.05, b[3] + 1.05]
            }
            // The ellipse's half extents along u and v; the pixels it
            // touches (centres at integer coordinates) lie within half a
            // pixel of it (a little more for rounding), and the refinement
            // looks 2 px further.
            None => {
                let reach = img.half_extents().map(|r| r + 0.55);
                let [u, v] = img.centre;
                [u - reach[0], v - reach[1], u + reach[0], v + reach[1]]
            }
        };
        let mut truth = Truth::Inside;
        for &j in &self.expected[view] {
            let Some(img) = sphere_image(intr, &pose.to_camera(&markers[j]), radius) else {
                continue;
            };
            let [lo_u, lo_v, hi_u, hi_v] = match scenario.rolling_shutter() {
                None => image_box(&img),
                // Read by a rolling shutter: the image is the sphere's at
                // the instant each row was read, which lies between its
                // images at the instants its first and last rows were
                // (the rolling centre's, ± the rows' span in line times,
                // half again for the rows' stretch).
                Some(shutter) => {
                    let moving = world.moving_marker(scenario, view / 2, view % 2, j);
                    let Some((_, tau)) = rolling_centre(intr, lens, shutter, &moving, radius) else {
                        continue;
                    };
                    let span = 1.5 * shutter.line_time_s * (img.half_extents()[1] + 2.0);
                    let boxes: Option<Vec<[f64; 4]>> = [tau - span, tau + span]
                        .iter()
                        .map(|t| sphere_image(intr, &moving.at(*t), radius).map(|i| image_box(&i)))
                        .collect();
                    let Some(boxes) = boxes else { continue };
                    let (a, b) = (boxes[0], boxes[1]);
                    [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]
                }
            };
            let full = Rect::full(self.width, self.height);
            let Some(b) = pixels_centred_in([lo_u, lo_v, hi_u, hi_v], REFINE_PAD, &full) else {
                continue;
            };
            if windows.iter().any(|r| r.contains_box(b)) {
                continue;
            }
            // A marker seen whole that reaches past its window is a miss;
            // one seen in part (occluded, or clipped by the image's edge)
            // may have its hidden part anywhere in the ellipse.
            let area = img.area();
            let seen = blobs.iter().find(|b| b.robot == j).map_or(0.0, |b| b.area_px);
            if seen >= WHOLE_AREA * area {
                return Truth::Missed;
            }
            truth = Truth::Partial;
        }
        truth
    }

    /// Records a frame's blobs (every view's final ones, at `world`).
    pub fn update(&mut self, scenario: &Scenario, world: &WorldSnapshot, blobs: &[Vec<Blob>]) {
        if !self.enabled {
            return;
        }
        // Every track is from this frame on: the intervals before it are
        // done with.
        while self.peaks.front().is_some_and(|(t, _)| *t <= world.t) {
            self.peaks.pop_front();
        }
        let intr = scenario.intrinsics();
        let extent = self.extent;
        let rho2 = extent[0] * extent[0] + extent[1] * extent[1];
        for (view, found) in blobs.iter().enumerate() {
            for (j, slot) in self.tracks[view].iter_mut().enumerate() {
                let Some(b) = found.iter().find(|b| b.robot == j) else {
                    *slot = None;
                    continue;
                };
                let centroid = [b.centroid_u, b.centroid_v];
                let velocity = match slot {
                    Some(last) if world.t > last.t => [
                        (centroid[0] - last.centroid[0]) / (world.t - last.t),
                        (centroid[1] - last.centroid[1]) / (world.t - last.t),
                    ],
                    _ => [0.0; 2],
                };
                // A sphere of radius R at distance d images to a disc of
                // area π (f R / d)²; the depth is at least d cos θ.
                let distance =
                    intr.focal_px * scenario.marker().radius * (std::f64::consts::PI / b.area_px.max(1.0)).sqrt();
                let depth = distance / (1.0 + rho2).sqrt();
                *slot = Some(Track {
                    bbox: b.bbox,
                    centroid,
                    t: world.t,
                    velocity,
                    depth,
                });
            }
        }
    }
}

/// The labelled box `bbox` moved by `shift` and grown by `grow` (px, per
/// axis), clipped to the image.
fn window_around(bbox: [u32; 4], shift: [f64; 2], grow: [i64; 2], width: u32, height: u32) -> Rect {
    let b = bbox.map(|x| x as f64);
    let clip = |x: i64, n: u32| x.clamp(0, n as i64 - 1) as u32;
    Rect::of_box([
        clip((b[0] + shift[0]).floor() as i64 - grow[0], width),
        clip((b[1] + shift[1]).floor() as i64 - grow[1], height),
        clip((b[2] + shift[0]).ceil() as i64 + grow[0], width),
        clip((b[3] + shift[1]).ceil() as i64 + grow[1], height),
    ])
}

/// The windows of a (pinhole) view measured whole, rendered only where
/// the scene's markers can draw: each marker's [`marker_reach`] grown by
/// the refinement border and one pixel more (so that no pixel of its
/// blob lies on a window's edge), merged. Every other pixel of the
/// whole view is background or arm, exactly grey (r = g = b), so the
/// extractor labels none there: every labelled pixel of the whole view
/// lies in a window, each component and its refinement window in one,
/// and the blobs are the whole view's bit for bit. `None` where a
/// marker's reach is not bounded: the view is rendered whole.
pub fn marker_windows(scenario: &Scenario, world: &WorldSnapshot, view: usize) -> Option<Vec<Rect>> {
    let intr = scenario.intrinsics();
    let pose = camera_of(scenario, world, view);
    let radius = scenario.marker().radius;
    let mut rects = Vec::new();
    for (j, marker) in world.markers().iter().enumerate() {
        let reach = match scenario.rolling_shutter() {
            None => marker_reach(&pose.to_camera(marker), radius, intr),
            Some(shutter) => rolling_marker_reach(
                &world.moving_marker(scenario, view / 2, view % 2, j),
                radius,
                intr,
                shutter,
            ),
        };
        let b = match reach {
            MarkerReach::Hidden => continue,
            MarkerReach::Unbounded => return None,
            MarkerReach::Within(b) => b,
        };
        if let Some(b) = pixels_centred_in(b, REFINE_PAD + 1.0, &Rect::full(intr.width, intr.height)) {
            rects.push(Rect::of_box(b));
        }
    }
    Some(merge_touching(rects))
}

/// The windows tracking settles on around markers that stand still (each
/// blob's box grown by the border alone, merged): what `bench` times.
pub fn still_windows(blobs: &[Blob], width: u32, height: u32) -> Vec<Rect> {
    merge_touching(
        blobs
            .iter()
            .map(|b| window_around(b.bbox, [0.0; 2], [BORDER; 2], width, height))
            .collect(),
    )
}

/// The pose of a view's camera (left or right of its follower).
fn camera_of(scenario: &Scenario, world: &WorldSnapshot, view: usize) -> crate::model::kinematics::CameraPose {
    world.cameras[view / 2].stereo_pair(scenario.mount().baseline)[view % 2]
}

/// The largest |x| and |y| of the image's corners in normalised
/// coordinates (through a lens: of the corners' pinhole pre-images,
/// farther out under a barrel lens).
fn image_extent(scenario: &Scenario) -> [f64; 2] {
    let intr = scenario.intrinsics();
    let (w, h) = (intr.width as f64, intr.height as f64);
    let mut extent = [0.0f64; 2];
    for lens in scenario.lens() {
        for [u, v] in [[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]] {
            let [x, y] = undistort_pixel(intr, lens, u, v).unwrap_or([u, v]);
            extent[0] = extent[0].max((x - intr.cx).abs() / intr.focal_px);
            extent[1] = extent[1].max((y - intr.cy).abs() / intr.focal_px);
        }
    }
    extent
}

/// The most a unit relative velocity of a point at depth 1 moves its image
/// anywhere within |x| ≤ `x`, |y| ≤ `y` (normalised), for velocities with
/// no component along the camera's x axis (the world vertical: cameras and
/// markers move in the horizontal plane). The translational part of the
/// point's interaction matrix (Chaumette & Hutchinson 2006, eq. 11) is then
/// ẋ = −x V_z, ẏ = V_y − y V_z (sign aside), whose largest singular value is
/// √λ_max of [[1, −y], [−y, x² + y²]], growing with |x| and |y|: largest at
/// the corner.
fn translation_gain(x: f64, y: f64) -> f64 {
    let trace = 1.0 + x * x + y * y;
    (0.5 * (trace + (trace * trace - 4.0 * x * x).max(0.0).sqrt())).sqrt()
}

/// The most a unit angular velocity about the camera's x axis (the world
/// vertical, about which a planar arm turns its camera) moves the image of
/// a point within |x| ≤ `x`, |y| ≤ `y`: the rotational part of the
/// interaction matrix gives ẋ = x y ω, ẏ = (1 + y²) ω, growing with |x|
/// and |y|.
fn rotation_gain(x: f64, y: f64) -> f64 {
    (x * x * y * y + (1.0 + y * y).powi(2)).sqrt()
}

/// The largest factor by which the true lenses stretch a small motion of
/// the pinhole image (the spectral norm of the lens's Jacobian) over the
/// image, on a grid of its pixels, with 5 % to spare for what lies between
/// grid points; 1 without a lens.
fn lens_gain(scenario: &Scenario) -> f64 {
    let intr = scenario.intrinsics();
    let mut gain: f64 = 1.0;
    for lens in scenario.lens().iter().filter(|d| !d.is_none()) {
        for gv in 0..=16 {
            for gu in 0..=16 {
                let u = -0.5 + intr.width as f64 * gu as f64 / 16.0;
                let v = -0.5 + intr.height as f64 * gv as f64 / 16.0;
                let Some([x, y]) = undistort_pixel(intr, lens, u, v) else {
                    continue;
                };
                let j = lens.jacobian((x - intr.cx) / intr.focal_px, (y - intr.cy) / intr.focal_px);
                // Spectral norm of a 2×2 matrix from its Frobenius norm and determinant.
                let fro2 = j[0][0].powi(2) + j[0][1].powi(2) + j[1][0].powi(2) + j[1][1].powi(2);
                let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
                let sigma = ((fro2 + (fro2 * fro2 - 4.0 * det * det).max(0.0).sqrt()) / 2.0).sqrt();
                gain = gain.max(1.05 * sigma);
            }
        }
    }
    gain
}

/// The bound ṡ (module docs) on how fast a marker's image moves in `view`,
/// px/s, from the peak speeds of the observing follower (`observer`) and
/// of the marker's robot (`marker`) over the interval (`extent`:
/// [`image_extent`]).
fn image_speed_bound(
    scenario: &Scenario,
    world: &WorldSnapshot,
    view: usize,
    observer: &PeakSpeeds,
    marker: &PeakSpeeds,
    depth: f64,
    extent: [f64; 2],
) -> f64 {
    let f = scenario.intrinsics().focal_px;
    let robot = &world.robots[view / 2];
    let c = camera_of(scenario, world, view).origin;
    let horizontal = |p: Vector3<f64>| (p[0] * p[0] + p[1] * p[1]).sqrt();
    let e = elbow(scenario.arm(), &robot.base, &robot.q);
    // The camera's lever arms about the two joints: about the elbow a
    // rigid one, about the base at most the upper arm's length more,
    // whatever the arm does over the interval.
    let from_elbow = horizontal(c - Vector3::new(e[0], e[1], c[2]));
    let from_base = scenario.arm().l1 + from_elbow;
    let v_cam = observer.joint[0] * from_base + observer.joint[1] * from_elbow;
    let [x, y] = extent;
    f * (v_cam + marker.marker) * translation_gain(x, y) / depth.max(1e-6) + f * observer.turn * rotation_gain(x, y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The image velocity of a point at `p` (camera frame) seen from a
    /// camera translating at `v` (no x component) and turning at `omega`
    /// about its x axis, by a central difference of its projection.
    fn image_velocity(p: Vector3<f64>, v: Vector3<f64>, omega: f64) -> [f64; 2] {
        let at = |t: f64| {
            // The point relative to the moved camera: translated back, then
            // turned the other way about x.
            let q = p - v * t;
            let (s, c) = (-omega * t).sin_cos();
            let r = Vector3::new(q[0], c * q[1] - s * q[2], s * q[1] + c * q[2]);
            [r[0] / r[2], r[1] / r[2]]
        };
        let dt = 1e-6;
        let (a, b) = (at(dt), at(-dt));
        [(a[0] - b[0]) / (2.0 * dt), (a[1] - b[1]) / (2.0 * dt)]
    }

    #[test]
    fn the_speed_bound_holds_anywhere_in_the_image_and_is_tight_at_its_corner() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (xmax, ymax) = (0.8, 0.6);
        let mut tightest: f64 = 0.0;
        for _ in 0..20_000 {
            let (x, y) = (rng.random_range(-xmax..=xmax), rng.random_range(-ymax..=ymax));
            let z = rng.random_range(0.2..3.0);
            let p = Vector3::new(x * z, y * z, z);
            let v = Vector3::new(0.0, rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let omega = rng.random_range(-2.0..2.0);
            let [du, dv] = image_velocity(p, v, omega);
            let speed = (du * du + dv * dv).sqrt();
            let bound = v.norm() / z * translation_gain(xmax, ymax) + omega.abs() * rotation_gain(xmax, ymax);
            assert!(speed <= bound * (1.0 + 1e-6), "{speed} > {bound} at ({x}, {y}, {z})");
            tightest = tightest.max(speed / bound);
        }
        assert!(tightest > 0.9, "the bound is far from tight: {tightest}");
        // At the corner, each gain is reached: turning alone, and the
        // translation along the matrix's top singular direction.
        let [du, dv] = image_velocity(Vector3::new(xmax, ymax, 1.0), Vector3::zeros(), 1.0);
        assert!(((du * du + dv * dv).sqrt() - rotation_gain(xmax, ymax)).abs() < 1e-6);
        // Both never exceed the isotropic gains they replace.
        let rho2 = xmax * xmax + ymax * ymax;
        assert!(translation_gain(xmax, ymax) <= (2.0 + rho2).sqrt());
        assert!(rotation_gain(xmax, ymax) <= 1.0 + rho2);
    }
}
