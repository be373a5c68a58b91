//! The closed loop: RK4 plants at the control rate, measurements at the
//! camera rate through the [`Measurement`] seam, the containment
//! controllers of section 4 in between. This module names neither wgpu
//! nor the renderer: a rendered measurement is one implementation of the
//! trait, in a layer above (`crate::rendered`).
//!
//! One control step is made of named stages, in this order:
//! 1. `camera_frame` — when a frame is due: snapshot the world, ask the
//!    measurement what every follower sees, pass it through the sensor
//!    models (frame drops, latency), update each follower's neighbour
//!    tracks and its target point (6)–(7) ([`tracker`]);
//! 2. `predict_targets` — between frames, hold the target features or
//!    integrate (10), as the scenario says;
//! 3. `control` — every follower's law, known only through the
//!    [`crate::control::Controller`] trait, and its command through the
//!    actuators' limits (each follower's state, law and report in
//!    [`follower`]);
//! 4. `bookkeeping` — containment, hull and Theorem 1 statistics
//!    ([`stats`]; at camera frames the steady-state ones over the
//!    scenario's window from the ground truth, [`steady`]);
//! 5. `integrate` — one RK4 step of every true plant.

mod analytic;
mod estimation;
mod follower;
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
use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::control::{Actuation, Controller, ModelError, Observation, Reference, TargetFeedback};
use crate::error::{Error, Result};
use crate::model::dynamics::{NominalDynamics, Plant, actuate};
use crate::model::hull::{convex_hull, hull_contains};
use crate::model::kinematics;
use crate::model::stereo::{image_jacobian, object_jacobian, robot_jacobian};
use crate::scenario::{BetweenFrames, Desired, Feedback, Scenario};
use crate::world::{PeakSpeeds, WorldSnapshot};
use follower::{Applied, FollowerRun};
use metrics::{Crossings, Separation};
use stats::{Gains, StepRecord};
use steady::FrameRecord;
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
pub struct Simulation<'s> {
    scenario: &'s Scenario,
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
    /// the controllers the truth.
    pending: VecDeque<(MeasurementSet, Option<FrameTruth>)>,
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
    /// The faults the tests inject ([`Faults`]); none in a user's run.
    faults: Faults,
    /// Closest approaches and path crossings, updated at every frame.
    separation: Separation,
    crossings: Crossings,
}

impl<'s> Simulation<'s> {
    pub fn new(scenario: &'s Scenario) -> Self {
        let followers = (0..scenario.followers().len())
            .map(|i| FollowerRun::new(scenario, i))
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
            scenario,
            model: NominalDynamics,
            plant: Plant {
                params: *scenario.plant(),
            },
            followers,
            leader_q,
            peak_speeds: vec![PeakSpeeds::default(); scenario.followers().len()],
            last_frame_t: 0.0,
            pending: VecDeque::new(),
            true_e: vec![Vector3::zeros(); scenario.followers().len()],
            truth_now: None,
            drop_rng,
            events: Vec::new(),
            forwarded: 0,
            camera_frames: 0,
            steps_done: 0,
            faults: Faults::default(),
            separation: Separation::default(),
            crossings: Crossings::default(),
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
        let sc = self.scenario;
        let steps = sc.control_steps();
        let mut next_frame = 0usize;
        for k in 0..=steps {
            let t = k as f64 * sc.dt();
            let frame_due = next_frame as f64 / sc.camera_rate_hz() <= t + 1e-6 * sc.dt();
            if frame_due {
                if sink.interrupted() {
                    return Err(Error::Interrupted { t });
                }
                next_frame += 1;
                self.camera_frame(t, measurement, sink)?;
            } else {
                self.predict_targets();
            }
            if k == steps {
                if frame_due {
                    let (leader_tips, targets) = self.frame_metrics(t);
                    self.sample(t, &leader_tips, &targets, sink)?;
                }
                break;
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
        }
        Ok(())
    }

    fn leader_tips(&self, t: f64) -> Vec<Vector2<f64>> {
        self.scenario.leaders().iter().map(|l| l.trajectory.tip(t)).collect()
    }

    fn snapshot(&mut self, t: f64) -> WorldSnapshot {
        let sc = self.scenario;
        for (l, q) in sc.leaders().iter().zip(self.leader_q.iter_mut()) {
            // The trajectory was checked against the arm's reach at
            // validation; between those samples keep the last solution.
            if let Ok(new_q) = l.trajectory.joint_angles(sc.arm(), t) {
                *q = new_q;
            }
        }
        let followers: Vec<_> = self.followers.iter().map(|f| (f.q, f.qdot)).collect();
        let mut world = WorldSnapshot::new(sc, t, &followers, &self.leader_q);
        // The interval since the last frame ends here, and the next one
        // starts here.
        let m = self.followers.len();
        for (robot, peak) in world.robots.iter_mut().zip(self.peak_speeds.iter_mut()) {
            let now = robot.peak;
            robot.peak = peak.max(now);
            *peak = now;
        }
        for (robot, l) in world.robots[m..].iter_mut().zip(sc.leaders()) {
            robot.peak = PeakSpeeds::leader(&l.trajectory, self.last_frame_t, t);
        }
        self.last_frame_t = t;
        world
    }

    /// Folds the followers' speeds now into their peaks since the last
    /// frame.
    fn track_peak_speeds(&mut self) {
        let arm = self.scenario.arm();
        for (f, peak) in self.followers.iter().zip(self.peak_speeds.iter_mut()) {
            *peak = peak.max(PeakSpeeds::follower(arm, &f.q, &f.qdot));
        }
    }

    /// Stage 1: measure, apply frame drops and latency, update tracks and
    /// target points.
    ///
    /// With `latency_frames` = L ≥ 1 the frame taken now is needed only L
    /// frames later, so (when `[render] pipelined`) it stays in flight,
    /// drawing on the GPU while the loop runs on, and is collected at the
    /// next frame; the frame used now is the one taken L frames ago either
    /// way.
    fn camera_frame(&mut self, t: f64, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<()> {
        let sc = self.scenario;
        let latency = sc.noise().latency_frames as usize;
        let max = measurement.max_in_flight().max(1);
        let keep = if sc.render().pipelined { latency.min(max - 1) } else { 0 };
        while measurement.in_flight() >= max {
            self.collect_frame(measurement, sink)?;
        }
        let world = self.snapshot(t);
        for (i, e) in self.true_e.iter_mut().enumerate() {
            *e = world.true_image_error(sc, i);
        }
        if sc.logs_estimates() {
            self.truth_now = Some(FrameTruth::of(sc, &world));
        }
        measurement.submit(sc, world)?;
        while measurement.in_flight() > keep {
            self.collect_frame(measurement, sink)?;
        }
        if self.pending.len() + measurement.in_flight() <= latency {
            return Ok(());
        }
        let (set, truth) = self
            .pending
            .pop_front()
            .expect("the frame taken L frames ago is collected");
        let drop_prob = sc.noise().drop_prob;
        for (i, f) in self.followers.iter_mut().enumerate() {
            if drop_prob > 0.0 && self.drop_rng.random::<f64>() < drop_prob {
                f.tracker.frame_dropped();
                self.events.push(Event {
                    t,
                    follower: sc.followers()[i].id.clone(),
                    kind: EventKind::FrameDropped,
                    detail: format!("frame of t = {:.3} s lost", set.t),
                });
                continue;
            }
            let seen_truth = truth.as_ref().map(|tr| tr.neighbours[i].as_slice());
            let pose_now = kinematics::left_camera_pose(sc.arm(), sc.mount(), &sc.followers()[i].base, &f.q);
            f.tracker.update(
                sc,
                i,
                t,
                set.t,
                &set.followers[i],
                seen_truth,
                &set.cameras[i],
                &pose_now,
                &mut self.events,
            );
            if let Some(tr) = &truth {
                f.set_point.set_true(tr.own[i]);
            }
            let detail = match f.set_point.update(set.own[i].as_ref()) {
                setpoint::Taught::No => None,
                setpoint::Taught::First => Some(format!(
                    "from the own marker's first measurement (then the median of its first {} frames)",
                    f.set_point.frames()
                )),
                setpoint::Taught::Again { moved_px } => Some(format!(
                    "again: the median of the own marker's view moved by {moved_px:.2} px for two blocks of {} frames",
                    f.set_point.frames()
                )),
            };
            if let Some(detail) = detail {
                let m_d = f.set_point.m_d();
                self.events.push(Event {
                    t,
                    follower: sc.followers()[i].id.clone(),
                    kind: EventKind::SetPointTaught,
                    detail: format!("m_d = ({:.3}, {:.3}, {:.3}) px {detail}", m_d[0], m_d[1], m_d[2]),
                });
            }
        }
        Ok(())
    }

    /// Collects the oldest frame in flight: hands it to the sink and queues
    /// its measurements for the latency model.
    fn collect_frame(&mut self, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<()> {
        let Measured { world, set } = measurement
            .collect(self.scenario)?
            .expect("collect_frame with a frame in flight");
        sink.camera_frame(self.camera_frames, &world, &set, measurement.images())?;
        self.camera_frames += 1;
        let sc = self.scenario;
        let wanted = sc.feedback() == Feedback::True
            || sc.desired() == Desired::True
            || self.followers.iter().any(|f| f.tracker.needs_truth());
        let truth = wanted.then(|| FrameTruth::of(sc, &world));
        self.pending.push_back((set, truth));
        Ok(())
    }

    /// Stage 2: between frames, hold or predict the target features.
    fn predict_targets(&mut self) {
        let sc = self.scenario;
        if sc.between_frames() != BetweenFrames::Predict {
            return;
        }
        let stereo = sc.controller_stereo();
        for f in &mut self.followers {
            let q = f.q;
            if let Some(target) = f.tracker.target_mut() {
                let j = robot_jacobian(
                    &image_jacobian(&stereo, &target.m),
                    &kinematics::camera_twist_jacobian(sc.arm(), sc.mount(), &q),
                );
                let mdot = j * f.qdot + object_jacobian(&stereo, &target.m) * target.velocity;
                target.m += mdot * sc.dt();
            }
        }
    }

    /// Stage 3: every follower's law, given what the follower has
    /// ([`Observation`]); its command through the actuators' limits.
    fn control(&mut self, t: f64, new_frame: bool) -> Result<()> {
        let sc = self.scenario;
        let stereo = sc.controller_stereo();
        let (plant, model) = (&self.plant, &self.model);
        for (i, f) in self.followers.iter_mut().enumerate() {
            let feedback = f.tracker.target().map(|target| TargetFeedback {
                m: target.m,
                robot_jacobian: robot_jacobian(
                    &image_jacobian(&stereo, &target.m),
                    &kinematics::camera_twist_jacobian(sc.arm(), sc.mount(), &f.q),
                ),
                object_jacobian: object_jacobian(&stereo, &target.m),
                target_velocity: target.velocity,
            });
            let m_d = f.set_point.m_d();
            let (q, qdot) = (f.q, f.qdot);
            let omega = |qdot_r: &Vector2<f64>, qddot_r: &Vector2<f64>| {
                model_error(plant, model, t, &q, &qdot, qdot_r, qddot_r)
            };
            let obs = Observation {
                t,
                dt: sc.dt(),
                q,
                qdot,
                m_d,
                target: feedback.as_ref(),
                model,
                new_frame,
                neighbours: f.tracker.views(),
                model_error: f.controller.needs_model_error().then_some(&omega as ModelError),
            };
            let id = &sc.followers()[i].id;
            let controller = &mut f.controller;
            let command =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| controller.step(&obs))).map_err(|panic| {
                    law_failed(
                        id,
                        t,
                        f.controller.law(),
                        format!("the law panicked: {}", panic_text(&panic)),
                    )
                })?;
            let (mut tau, joint_velocity) = match command.actuation {
                Actuation::Torque(tau) => (tau, None),
                Actuation::JointVelocity(v) => (Vector2::zeros(), Some(v)),
            };
            if i == 0 && self.faults.nan_torque_at.is_some_and(|at| t >= at) {
                tau[0] = f64::NAN;
            }
            if !tau.iter().all(|v| v.is_finite()) {
                return Err(law_failed(
                    id,
                    t,
                    f.controller.law(),
                    format!("torque τ is not finite ({:?})", tau.as_slice()),
                ));
            }
            if let Some(v) = joint_velocity.filter(|v| !v.iter().all(|x| x.is_finite())) {
                return Err(law_failed(
                    id,
                    t,
                    f.controller.law(),
                    format!("joint rates q̇ are not finite ({:?})", v.as_slice()),
                ));
            }
            // What the actuators give of it: the plant gets, and the logs
            // show, the limited torque.
            if joint_velocity.is_none() {
                let last = f.applied.as_ref().map(|last| last.tau);
                let (limited, saturated) = actuate(sc.plant(), &tau, last.as_ref(), sc.dt());
                tau = limited;
                if saturated {
                    if f.stats.saturated_steps == 0 {
                        self.events.push(Event {
                            t,
                            follower: id.clone(),
                            kind: EventKind::TorqueSaturated,
                            detail:
                                "the commanded torque exceeds the actuators' limit (torque_limit, torque_rate_limit)"
                                    .into(),
                        });
                    }
                    f.stats.saturated_steps += 1;
                }
            }
            let (damped, s_min) = command.servo.map_or((false, f64::NAN), |r| (r.damped, r.s_min));
            if damped != f.was_damped {
                self.events.push(Event {
                    t,
                    follower: id.clone(),
                    kind: if damped {
                        EventKind::DampingOn
                    } else {
                        EventKind::DampingOff
                    },
                    detail: format!("smallest singular value of J_i = {s_min:.3} px/rad"),
                });
                f.was_damped = damped;
            }
            if command.weights_bounded {
                if f.stats.bounded_steps == 0 {
                    self.events.push(Event {
                        t,
                        follower: id.clone(),
                        kind: EventKind::WeightBound,
                        detail: format!(
                            "‖Ŵ‖ reached its bound {} (rbf_weight_bound): adaptation projected from now on",
                            sc.controller().rbf.weight_bound
                        ),
                    });
                }
                f.stats.bounded_steps += 1;
            }
            f.applied = Some(Applied {
                tau,
                joint_velocity,
                servo: command.servo,
            });
        }
        Ok(())
    }

    /// Stage 4: statistics (image error, hull membership, Theorem 1).
    fn bookkeeping(&mut self, t: f64, step: usize) {
        let sc = self.scenario;
        let hull = convex_hull(&self.leader_tips(t));
        let gains = Gains {
            kv: sc.controller().kv,
            gamma: sc.controller().gamma,
            eta: sc.controller().rbf.eta,
            dt: sc.dt(),
        };
        let last_half = step >= sc.control_steps() / 2;
        for (spec, f) in sc.followers().iter().zip(self.followers.iter_mut()) {
            let applied = f.applied.as_ref().expect("control ran this step");
            let tip = kinematics::tip(sc.arm(), &spec.base, &f.q);
            let servo = applied.servo.unwrap_or_else(Reference::none);
            let omega = model_error(
                &self.plant,
                &self.model,
                t,
                &f.q,
                &f.qdot,
                &servo.qdot_r,
                &servo.qddot_r,
            );
            let s = servo.s;
            let record = StepRecord {
                image_error: f.tracker.target().map(|target| (f.set_point.m_d() - target.m).norm()),
                last_half,
                damped: servo.damped,
                inside_hull: hull_contains(&hull, &tip),
                s,
                s_m_s: (s.transpose() * self.plant.mass_matrix(&f.q) * s)[0],
                omega,
                weight_norm2: f.controller.weight_norm().powi(2),
                tau: applied.tau,
            };
            f.stats.record(step, &record, &gains);
        }
    }

    /// Stage 5: one RK4 step of every true plant, τ held.
    fn integrate(&mut self, t: f64) -> Result<()> {
        let sc = self.scenario;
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

    /// At a camera frame: every follower's estimates against their truth
    /// and its steady-state statistics, and every robot's tip into the
    /// closest-approach and path-crossing metrics. Returns the leaders'
    /// tips and the followers' containment targets then.
    fn frame_metrics(&mut self, t: f64) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
        let sc = self.scenario;
        let followers: Vec<Vector2<f64>> = sc
            .followers()
            .iter()
            .zip(&self.followers)
            .map(|(spec, f)| kinematics::tip(sc.arm(), &spec.base, &f.q))
            .collect();
        if let Some(truth) = &self.truth_now {
            for (f, truth) in self.followers.iter_mut().zip(&truth.neighbours) {
                let nan = Vector3::repeat(f64::NAN);
                f.estimates = f
                    .tracker
                    .estimates()
                    .zip(truth)
                    .map(|((neighbour, e), tr)| EstimateSample {
                        neighbour,
                        position: e.map_or(nan, |e| e.position_world),
                        velocity: e.map_or(nan, |e| e.velocity_world),
                        covariance: e.and_then(|e| e.covariance),
                        true_position: tr.position,
                        true_velocity: tr.velocity,
                    })
                    .collect();
                f.estimation.record(&f.estimates);
            }
        }
        let leader_tips = self.leader_tips(t);
        let hull = convex_hull(&leader_tips);
        let targets = sc.graph().containment_targets(&leader_tips);
        for (((f, tip), target), true_e) in self
            .followers
            .iter_mut()
            .zip(&followers)
            .zip(&targets)
            .zip(&self.true_e)
        {
            f.steady.record(&FrameRecord {
                t,
                containment_error: (tip - target).norm(),
                inside_hull: hull_contains(&hull, tip),
                true_image_error: true_e.norm(),
                measured_image_error: f.tracker.target().map(|target| (f.set_point.m_d() - target.m).norm()),
            });
        }
        self.crossings.frame(t, &followers);
        let mut tips = followers;
        tips.extend(&leader_tips);
        self.separation.frame(t, &tips, sc.followers().len());
        (leader_tips, targets)
    }

    /// The time series' row at `t`, with the leaders' tips and the
    /// followers' containment targets then.
    fn sample(
        &self,
        t: f64,
        leader_tips: &[Vector2<f64>],
        targets: &[Vector2<f64>],
        sink: &mut dyn SampleSink,
    ) -> Result<()> {
        let sc = self.scenario;
        let followers: Vec<FollowerSample> = sc
            .followers()
            .iter()
            .zip(&self.followers)
            .zip(targets)
            .zip(&self.true_e)
            .map(|(((spec, f), target), true_e)| f.sample(sc, spec, target, *true_e))
            .collect();
        sink.sample(&Sample {
            t,
            followers: &followers,
            leader_tips,
        })
    }

    fn report(mut self, measurement: &dyn Measurement, wall_s: f64) -> RunReport {
        let sc = self.scenario;
        let t_end = self.steps_done as f64 * sc.dt();
        let final_world = self.snapshot(t_end);
        let leader_tips = self.leader_tips(t_end);
        let targets = sc.graph().containment_targets(&leader_tips);
        let departures = stats::theorem_1_departures(sc, measurement.name());
        let followers = self
            .followers
            .iter()
            .zip(&targets)
            .enumerate()
            .map(|(i, (f, target))| f.report(sc, i, target, t_end, &self.separation, &self.crossings, &departures))
            .collect();
        RunReport {
            followers,
            events: self.events,
            timing: Timing {
                wall_s,
                control_steps: self.steps_done,
                camera_frames: self.camera_frames,
                frames_rendered: measurement.frames_rendered(),
                realtime_factor: if wall_s > 0.0 { t_end / wall_s } else { f64::INFINITY },
            },
            adapter: measurement.adapter(),
            roi: measurement.roi(),
            measure: measurement.name(),
            ended_at_s: t_end,
            metrics_window_s: self
                .followers
                .first()
                .map_or(sc.metrics_window(), |f| f.steady.window_reached(t_end)),
            final_world,
            min_marker_distance: self.separation.overall().map(|a| PairApproach {
                robots: a.robots.map(|r| sc.robot_id(r).to_string()),
                distance_m: a.distance,
                t_s: a.t,
            }),
            path_crossings: self.crossings.found().len(),
        }
    }
}

/// ω of Theorem 1 for follower state (q, q̇) at time t and a given q̇_r,
/// q̈_r: (M − M̂) q̈_r + (C − Ĉ) q̇_r + (G − Ĝ) + d + τ_d.
fn model_error(
    plant: &Plant,
    model: &NominalDynamics,
    t: f64,
    q: &Vector2<f64>,
    qdot: &Vector2<f64>,
    qdot_r: &Vector2<f64>,
    qddot_r: &Vector2<f64>,
) -> Vector2<f64> {
    (plant.mass_matrix(q) - model.mass_matrix(q)) * qddot_r
        + (plant.coriolis(q, qdot) - model.coriolis(q, qdot)) * qdot_r
        + (plant.gravity(q) - model.gravity(q))
        + plant.friction(qdot)
        + plant.disturbance(t)
}

fn law_failed(robot: &str, t: f64, law: &str, what: String) -> Error {
    Error::LawFailed {
        robot: robot.into(),
        t,
        law: law.into(),
        what,
    }
}

/// The message a panic carried, if it was a string.
fn panic_text(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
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
