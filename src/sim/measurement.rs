//! The measurement seam: what a follower's stereo pair yields of its
//! neighbours at a camera frame. The loop knows this trait only; its
//! implementations are [`super::Analytic`] (exact projection) and the
//! rendered measurement of `crate::rendered` (pixels).

use crate::error::Result;
use crate::model::stereo::StereoObservation;
use crate::scenario::Scenario;
use crate::vision::camera::NotSeen;
use crate::vision::image::Image;
use crate::vision::truth::LossCause;
use crate::world::WorldSnapshot;

/// What follower i's stereo pair yields of one neighbour at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourMeasurement {
    /// Observed robot index.
    pub robot: usize,
    /// (x1, x2, y), or why the neighbour was not seen.
    pub observation: Result<StereoObservation, NotSeen>,
    /// For a failed observation: what the ground truth says happened (a
    /// rendered measurement checks every loss against the true scene).
    pub ground_truth: Option<LossCause>,
}

/// A follower's own marker as its own cameras measured it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnMarker {
    pub observation: StereoObservation,
    /// Σ α of its left and right blobs, px: the own marker is fixed to its
    /// cameras, so a smaller area means something passed in front of it.
    /// `None` where nothing can (analytic measurement).
    pub area_px: Option<[f64; 2]>,
}

/// Everything measured at one camera frame: per follower, one entry per
/// neighbour in the graph's order.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementSet {
    /// Time the frame was taken, s.
    pub t: f64,
    pub followers: Vec<Vec<NeighbourMeasurement>>,
    /// Each follower's own marker as its own cameras measured it (what a
    /// `taught` set-point is taught from); `None` where it was not. (Where
    /// each follower believes its camera was is the loop's, from its own
    /// encoders and geometry: `sim/camera.rs`.)
    pub own: Vec<Option<OwnMarker>>,
}

/// The adapter that rendered the frames (none for analytic measurement).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AdapterInfo {
    pub name: String,
    pub backend: String,
}

/// A camera frame as it is collected: the true world it was taken of and
/// what was measured in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    pub world: WorldSnapshot,
    pub set: MeasurementSet,
}

/// How followers learn where their neighbours are.
///
/// A frame is *submitted* when it is taken and *collected* when its
/// measurement is needed; frames are collected in the order they were
/// taken. In between, a measurement that renders lets the GPU draw while
/// the loop integrates: the time stamps are those of the worlds
/// submitted, whatever the order of the work (latency is modelled by
/// `[noise] latency_frames`, never caused by the pipeline).
pub trait Measurement {
    /// The `--measure` name of this implementation.
    fn name(&self) -> &'static str;
    /// Takes the frame of `world`. Fails only for faults (a lost GPU).
    fn submit(&mut self, scenario: &Scenario, world: WorldSnapshot) -> Result<()>;
    /// Measures the oldest frame submitted and not yet collected (`None`:
    /// there is none).
    fn collect(&mut self, scenario: &Scenario) -> Result<Option<Measured>>;
    /// Frames submitted and not yet collected.
    fn in_flight(&self) -> usize;
    /// How many frames may be in flight at once (the loop collects before
    /// it would submit more).
    fn max_in_flight(&self) -> usize {
        1
    }
    /// Measures one frame now; nothing may be in flight.
    fn measure(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> Result<MeasurementSet> {
        assert_eq!(self.in_flight(), 0, "measure with frames in flight");
        self.submit(scenario, world.clone())?;
        Ok(self.collect(scenario)?.expect("a frame was just submitted").set)
    }
    /// The GPU adapter, if this measurement renders.
    fn adapter(&self) -> Option<AdapterInfo> {
        None
    }
    /// What region-of-interest tracking rendered so far, if it runs.
    fn roi(&self) -> Option<super::RoiCounts> {
        None
    }
    /// Frames rendered and measured so far.
    fn frames_rendered(&self) -> usize {
        0
    }
    /// The images of the last frame collected, F1 left, F1 right, … (none
    /// if this measurement does not render or did not read them back).
    fn images(&self) -> &[Image] {
        &[]
    }
}
