//! The closed loop: RK4 plants at the control rate, measurements at the
//! camera rate through the [`Measurement`] seam, the containment
//! controllers of section 4 in between. This module names neither wgpu
//! nor the renderer: a rendered measurement is one implementation of the
//! trait, in a layer above (`crate::rendered`).
//!
//! One control step is made of named stages, in this order (the loop,
//! `steps`, stages 0 and 5 are here; the others each in a module of their
//! own):
//! 0. `read_joints` — every follower's joints through its encoders
//!    ([`joints`]: what its controller, camera pose and prediction use);
//! 1. `camera_frame` ([`camera`]) — when a frame is due: snapshot the
//!    world, ask the measurement what every follower sees, pass it through
//!    the sensor models (frame drops, latency), update each follower's
//!    neighbour tracks and its target point (6)–(7) ([`tracker`]);
//! 2. `predict_targets` ([`camera`]) — between frames, hold the target
//!    features or integrate (10), as the scenario says;
//! 3. `control` ([`command`]) — every follower's law, known only through
//!    the [`crate::control::Controller`] trait, and its command through
//!    the actuators' limits (each follower's state, law and report in
//!    [`follower`]);
//! 4. `bookkeeping` ([`bookkeeping`]) — containment, hull and Theorem 1
//!    statistics ([`stats`]; at camera frames the steady-state ones over
//!    the scenario's window from the ground truth, [`steady`]), and the
//!    report at the end;
//! 5. `integrate` — one RK4 step of every true plant.

mod analytic;
mod bookkeeping;
mod camera;
mod command;
mod estimation;
mod follower;
mod joints;
mod measurement;
mod metrics;
mod report;
mod setpoint;
mod stats;
mod steady;
mod tracker;
mod truth;

pub use analytic::Analytic;
pub use estimation::nees;
pub use measurement::{AdapterInfo, Measured, Measurement, MeasurementSet, NeighbourMeasurement, OwnMarker};
pub use report::{
    ClosestApproach, Ended, EstimateSample, EstimationReport, Event, EventKind, FollowerReport, FollowerSample,
    Interval, L2GainCheck, LossInterval, PairApproach, PathCrossing, RoiCounts, RunReport, Sample, SampleSink,
    SteadyState, Timing,
};

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::control::Controller;
use crate::error::{Error, Result};
use crate::model::dynamics::{NominalDynamics, Plant};
use crate::model::kinematics::CameraPose;
use crate::scenario::Scenario;
use crate::world::{PeakSpeeds, WorldSnapshot};
use follower::FollowerRun;
use metrics::{Crossings, Separation};
use truth::FrameTruth;

/// Faults the tests inject into a run to see that each ends as it should
/// (outputs finished, the error named): one value, hidden from the
/// documented API, set by the tests alone (the command line's flags for it
/// are hidden too). Default: none.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    /// Follower 1's first joint torque is NaN from this simulated time, s.
    pub nan_torque_at: Option<f64>,
    /// The GPU device is destroyed at the first frame at or after this
    /// simulated time, s (rendered runs).
    pub gpu_loss_at: Option<f64>,
    /// The region-of-interest speed bound takes this robot's marker
    /// (index in the scenario's order) to stand still, so that it can
    /// leave its windows (rendered runs).
    pub roi_still: Option<usize>,
}

/// The world at time `t` of an analytic run of `scenario` (the state the
/// `render` command and the golden images show). A `t` between control
/// steps is taken at the nearest step.
pub fn world_at(scenario: &Scenario, t: f64) -> Result<WorldSnapshot> {
    if t == 0.0 {
        return Ok(Simulation::new(scenario).snapshot(0.0));
    }
    let steps = (t / scenario.dt()).round();
    let duration = crate::scenario::Override::flag("--t", "duration", steps * scenario.dt());
    let sc = scenario.with_overrides(&[duration])?;
    Ok(run(&sc, &mut Analytic::new(sc.seed()), &mut Discard)?.final_world)
}

/// A sink that keeps nothing (runs wanted only for their report).
pub struct Discard;

impl SampleSink for Discard {
    fn sample(&mut self, _: &Sample) -> Result<()> {
        Ok(())
    }
}

/// Runs a scenario to the end.
pub fn run(scenario: &Scenario, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<RunReport> {
    Simulation::new(scenario).run(measurement, sink)
}

/// The state of a run in progress.
pub struct Simulation {
    /// The scenario, shared so that a run can own it (an environment
    /// stepping the run from outside keeps it beside the measurement).
    scenario: Arc<Scenario>,
    model: NominalDynamics,
    plant: Plant,
    followers: Vec<FollowerRun>,
    leader_q: Vec<Vector2<f64>>,
    /// Per follower, its largest speeds over the steps since the last
    /// camera frame, and that frame's time: the next snapshot's `peak`
    /// (the leaders' follows from their trajectories).
    peak_speeds: Vec<PeakSpeeds>,
    last_frame_t: f64,
    /// Frames collected and not yet delivered (latency), each with what
    /// exact sensors would have measured in it where the scenario feeds
    /// the controllers the truth, and each follower's believed camera pose
    /// when it was taken.
    pending: VecDeque<(MeasurementSet, Option<FrameTruth>, Vec<CameraPose>)>,
    /// Per frame in flight, in order: each follower's believed camera
    /// pose when it was taken (paired with the frame as it is collected).
    beliefs_in_flight: VecDeque<Vec<CameraPose>>,
    /// Every follower's true image error at the latest camera frame, px.
    true_e: Vec<Vector3<f64>>,
    /// The truth at the latest camera frame, where the scenario names an
    /// estimator (its estimates are logged against it).
    truth_now: Option<FrameTruth>,
    drop_rng: ChaCha8Rng,
    events: Vec<Event>,
    /// Events already handed to the sink.
    forwarded: usize,
    camera_frames: usize,
    /// Control steps integrated: the state is at steps_done · dt.
    steps_done: usize,
    /// Camera frames taken (submitted for measurement) so far.
    frames_taken: usize,
    /// Whether the last step (the frame at the final time) is done.
    finished: bool,
    /// The faults the tests inject ([`Faults`]); none in a user's run.
    faults: Faults,
    /// Closest approaches and path crossings, updated at every frame.
    separation: Separation,
    crossings: Crossings,
}

impl Simulation {
    pub fn new(scenario: &Scenario) -> Self {
        Self::shared(Arc::new(scenario.clone()))
    }

    /// A run of a scenario it shares.
    pub fn shared(scenario: Arc<Scenario>) -> Self {
        let followers = (0..scenario.followers().len())
            .map(|i| FollowerRun::new(&scenario, i))
            .collect();
        let leader_q = scenario
            .leaders()
            .iter()
            .map(|l| {
                l.trajectory
                    .joint_angles(scenario.arm(), 0.0)
                    .expect("validation checked the leaders' reach at t = 0")
            })
            .collect();
        let mut drop_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        drop_rng.set_stream(2);
        Self {
            model: NominalDynamics,
            plant: Plant {
                params: *scenario.plant(),
            },
            followers,
            leader_q,
            peak_speeds: vec![PeakSpeeds::default(); scenario.followers().len()],
            last_frame_t: 0.0,
            pending: VecDeque::new(),
            beliefs_in_flight: VecDeque::new(),
            true_e: vec![Vector3::zeros(); scenario.followers().len()],
            truth_now: None,
            drop_rng,
            events: Vec::new(),
            forwarded: 0,
            camera_frames: 0,
            steps_done: 0,
            frames_taken: 0,
            finished: false,
            faults: Faults::default(),
            separation: Separation::default(),
            crossings: Crossings::default(),
            scenario,
        }
    }

    /// Runs the followers with `controllers` (one per follower, in the
    /// scenario's order) in place of the laws the scenario names: a law
    /// of one's own through the library (`examples/custom_controller.rs`).
    pub fn with_controllers(mut self, controllers: Vec<Box<dyn Controller>>) -> Result<Self> {
        if controllers.len() != self.followers.len() {
            return Err(Error::Unsupported(format!(
                "with_controllers: {} controllers for {} followers (one each, in the scenario's order)",
                controllers.len(),
                self.followers.len()
            )));
        }
        for (f, c) in self.followers.iter_mut().zip(controllers) {
            f.controller = c;
        }
        Ok(self)
    }

    /// Runs follower `index` (in the scenario's order) with `controller`
    /// in place of the law the scenario names.
    pub fn with_controller(mut self, index: usize, controller: Box<dyn Controller>) -> Result<Self> {
        let m = self.followers.len();
        let follower = self
            .followers
            .get_mut(index)
            .ok_or_else(|| Error::Unsupported(format!("with_controller: follower {index} of {m} (they are 0..{m})")))?;
        follower.controller = controller;
        Ok(self)
    }

    /// Runs follower `index` (in the scenario's order) with estimators of
    /// `make`'s making, one per graph neighbour (given the neighbour's
    /// robot index), in place of the scenario's: an estimator of one's own
    /// through the library (`examples/custom_estimator.rs`).
    pub fn with_estimators(
        mut self,
        index: usize,
        make: &mut dyn FnMut(usize) -> Box<dyn crate::estimate::Estimator>,
    ) -> Result<Self> {
        let m = self.followers.len();
        let graph = self.scenario.graph();
        let follower = self
            .followers
            .get_mut(index)
            .ok_or_else(|| Error::Unsupported(format!("with_estimators: follower {index} of {m} (they are 0..{m})")))?;
        follower.tracker = tracker::Tracker::new(graph, index, make);
        Ok(self)
    }

    /// The faults a test injects ([`Faults`]: the loop acts on
    /// `nan_torque_at`).
    #[doc(hidden)]
    pub fn with_faults(mut self, faults: Faults) -> Self {
        self.faults = faults;
        self
    }

    /// Runs to `scenario.duration`, then takes one last frame at the final
    /// time for the final image errors.
    pub fn run(self, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<RunReport> {
        let ended = self.run_to_end(measurement, sink);
        match ended.failure {
            None => Ok(ended.report),
            Some(e) => Err(e),
        }
    }

    /// As [`Simulation::run`], but a run that fails (a non-finite state,
    /// a GPU fault, an interruption, a sink's I/O error) still hands back
    /// its report up to the failure, so every output can be finished.
    pub fn run_to_end(mut self, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Ended {
        let started = Instant::now();
        let failure = self.steps(measurement, sink).err();
        // Frames still in flight were taken: every output gets them, as in
        // an unpipelined run (after a GPU fault this fails again, and the
        // first failure is the one reported).
        let drained = (|| {
            while measurement.in_flight() > 0 {
                self.collect_frame(measurement, sink)?;
            }
            Ok::<(), Error>(())
        })();
        let failure = failure.or(drained.err());
        let unforwarded = &self.events[self.forwarded..];
        let sink_failure = unforwarded.iter().try_for_each(|e| sink.event(e)).err();
        self.forwarded = self.events.len();
        let wall_s = started.elapsed().as_secs_f64();
        Ended {
            report: self.report(measurement, wall_s),
            failure: failure.or(sink_failure),
        }
    }

    fn steps(&mut self, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<()> {
        while self.advance(measurement, sink)? {}
        Ok(())
    }

    /// Control step k = `steps_done`, its stages in order (the module's
    /// doc), then the state at (k + 1) dt; at the last step only the
    /// frame at the final time. `false` once the run is over: each call
    /// is a step of the run, which an environment stepping it from
    /// outside needs.
    fn advance(&mut self, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<bool> {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
        if self.finished {
            return Ok(false);
        }
        let steps = sc.control_steps();
        let k = self.steps_done;
        let t = k as f64 * sc.dt();
        let frame_due = self.frames_taken as f64 / sc.camera_rate_hz() <= t + 1e-6 * sc.dt();
        self.read_joints();
        if frame_due {
            if sink.interrupted() {
                return Err(Error::Interrupted { t });
            }
            self.frames_taken += 1;
            self.camera_frame(t, measurement, sink)?;
        } else {
            self.predict_targets();
        }
        if k == steps {
            if frame_due {
                let (leader_tips, targets) = self.frame_metrics(t);
                self.sample(t, &leader_tips, &targets, sink)?;
            }
            self.finished = true;
            return Ok(false);
        }
        self.control(t, frame_due)?;
        self.bookkeeping(t, k);
        if frame_due {
            let (leader_tips, targets) = self.frame_metrics(t);
            self.sample(t, &leader_tips, &targets, sink)?;
        }
        for e in &self.events[self.forwarded..] {
            sink.event(e)?;
        }
        self.forwarded = self.events.len();
        self.integrate(t)?;
        self.track_peak_speeds();
        self.steps_done = k + 1;
        Ok(true)
    }

    fn leader_tips(&self, t: f64) -> Vec<Vector2<f64>> {
        self.scenario.leaders().iter().map(|l| l.trajectory.tip(t)).collect()
    }

    /// Stage 0: every follower's joints read through its encoders.
    fn read_joints(&mut self) {
        let dt = self.scenario.dt();
        for f in &mut self.followers {
            f.joints.read(&f.q, dt);
        }
    }

    /// Stage 5: one RK4 step of every true plant, τ held.
    fn integrate(&mut self, t: f64) -> Result<()> {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
        let dt = sc.dt();
        for (spec, f) in sc.followers().iter().zip(self.followers.iter_mut()) {
            let applied = f.applied.as_ref().expect("control ran this step");
            let (q, qdot) = match applied.joint_velocity {
                // Velocity-controlled joints follow their command exactly.
                Some(v) => (f.q + v * dt, v),
                None => self.plant.rk4_step(t, dt, &f.q, &f.qdot, &applied.tau),
            };
            check_finite(&spec.id, t + dt, "joint angles q", q.as_slice())?;
            check_finite(&spec.id, t + dt, "joint velocities q̇", qdot.as_slice())?;
            f.q = q;
            f.qdot = qdot;
        }
        Ok(())
    }
}

fn check_finite(robot: &str, t: f64, quantity: &'static str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite {
            robot: robot.into(),
            t,
            quantity,
            value: values.to_vec(),
        })
    }
}
