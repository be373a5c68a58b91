//! The measurement seam: what a follower's stereo pair yields of its
//! neighbours at a camera frame, and its first implementation, exact
//! projection.

use std::collections::VecDeque;

use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::model::kinematics::{self, CameraPose};
use crate::model::stereo::StereoObservation;
use crate::scenario::Scenario;
use crate::vision::camera::{NotSeen, project_stereo};
use crate::vision::noise::jitter_observation;

/// One robot as the world has it at a camera frame (true state).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    pub base: Vector2<f64>,
    /// Joint angles (leaders: by inverse kinematics), rad.
    pub q: Vector2<f64>,
    /// Joint velocities, rad/s (zero for the kinematic leaders' arms).
    pub qdot: Vector2<f64>,
    /// Marker centre in the world, m.
    pub marker: Vector3<f64>,
    /// Marker velocity in the world, m/s.
    pub marker_velocity: Vector3<f64>,
}

/// The true world at a camera frame: what a measurement may look at.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldSnapshot {
    /// Simulated time, s.
    pub t: f64,
    /// Every robot, followers first (the paper's numbering).
    pub robots: Vec<RobotState>,
    /// Left camera pose of each follower.
    pub cameras: Vec<CameraPose>,
}

impl WorldSnapshot {
    /// The world with the followers at joint states (q, q̇) and the leaders
    /// on their trajectories at time `t`, their arms at `leader_q`.
    pub fn new(
        scenario: &Scenario,
        t: f64,
        followers: &[(Vector2<f64>, Vector2<f64>)],
        leader_q: &[Vector2<f64>],
    ) -> Self {
        let sc = scenario;
        let h = sc.marker.height;
        let on_plane = |p: Vector2<f64>, z: f64| Vector3::new(p[0], p[1], z);
        let mut robots = Vec::with_capacity(sc.robot_count());
        let mut cameras = Vec::with_capacity(sc.followers.len());
        for (f, (q, qdot)) in sc.followers.iter().zip(followers) {
            robots.push(RobotState {
                base: f.base,
                q: *q,
                qdot: *qdot,
                marker: on_plane(kinematics::tip(&sc.arm, &f.base, q), h),
                marker_velocity: on_plane(kinematics::tip_velocity(&sc.arm, q, qdot), 0.0),
            });
            cameras.push(kinematics::left_camera_pose(&sc.arm, &sc.mount, &f.base, q));
        }
        for (l, q) in sc.leaders.iter().zip(leader_q) {
            robots.push(RobotState {
                base: l.trajectory.base,
                q: *q,
                qdot: Vector2::zeros(),
                marker: on_plane(l.trajectory.tip(t), h),
                marker_velocity: on_plane(l.trajectory.tip_velocity(t), 0.0),
            });
        }
        Self { t, robots, cameras }
    }
}

/// What follower i's stereo pair yields of one neighbour at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourMeasurement {
    /// Observed robot index.
    pub robot: usize,
    /// (x1, x2, y), or why the neighbour was not seen.
    pub observation: Result<StereoObservation, NotSeen>,
    /// The neighbour's velocity in the follower's left camera frame, m/s
    /// (V_o^C of (5) for that neighbour), where the measurement knows it
    /// (analytic: exactly); `None` lets the loop estimate it from the
    /// measured positions.
    pub velocity_cam: Option<Vector3<f64>>,
    /// For a failed observation: what the ground truth says happened (a
    /// rendered measurement checks every loss against the true scene).
    pub ground_truth: Option<LossCause>,
}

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

/// Everything measured at one camera frame: per follower, one entry per
/// neighbour in the graph's order.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementSet {
    /// Time the frame was taken, s.
    pub t: f64,
    pub followers: Vec<Vec<NeighbourMeasurement>>,
    /// Each follower's left camera pose when the frame was taken, from its
    /// own joint angles and kinematics (what it needs to place what it saw
    /// in its base frame).
    pub cameras: Vec<CameraPose>,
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
    /// Frames rendered and measured so far.
    fn frames_rendered(&self) -> usize {
        0
    }
    /// The images of the last frame collected, F1 left, F1 right, … (none
    /// if this measurement does not render or did not read them back).
    fn images(&self) -> &[crate::render::Image] {
        &[]
    }
}

/// Exact pinhole projection of each marker centre into both cameras, with
/// field-of-view and behind-camera checks, plus optional centroid jitter
/// (`[noise] centroid_sigma_px`). The target velocity is exact.
pub struct Analytic {
    rng: ChaCha8Rng,
    /// Frames submitted, measured when collected.
    submitted: VecDeque<WorldSnapshot>,
}

impl Analytic {
    pub fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        Self {
            rng,
            submitted: VecDeque::new(),
        }
    }
}

impl Measurement for Analytic {
    fn name(&self) -> &'static str {
        "analytic"
    }

    fn submit(&mut self, _scenario: &Scenario, world: WorldSnapshot) -> Result<()> {
        self.submitted.push_back(world);
        Ok(())
    }

    fn in_flight(&self) -> usize {
        self.submitted.len()
    }

    fn collect(&mut self, scenario: &Scenario) -> Result<Option<Measured>> {
        let Some(world) = self.submitted.pop_front() else {
            return Ok(None);
        };
        let stereo = scenario.stereo();
        let sigma = scenario.noise.centroid_sigma_px;
        let followers = (0..scenario.followers.len())
            .map(|i| {
                let cam = &world.cameras[i];
                scenario
                    .graph
                    .neighbours(i)
                    .map(|(j, _)| {
                        let r = &world.robots[j];
                        NeighbourMeasurement {
                            robot: j,
                            observation: project_stereo(&scenario.intrinsics, &stereo, cam, &r.marker)
                                .map(|o| jitter_observation(&o, sigma, &mut self.rng)),
                            velocity_cam: Some(cam.rotate_to_camera(&r.marker_velocity)),
                            ground_truth: None,
                        }
                    })
                    .collect()
            })
            .collect();
        let set = MeasurementSet {
            t: world.t,
            followers,
            cameras: world.cameras.clone(),
        };
        Ok(Some(Measured { world, set }))
    }
}
