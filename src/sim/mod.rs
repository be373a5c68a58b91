//! The closed loop: RK4 plants at the control rate, measurements at the
//! camera rate through the [`Measurement`] seam, the containment
//! controllers of section 4 in between.
//!
//! One control step is made of named stages, in this order:
//! 1. `camera_frame` — when a frame is due: snapshot the world, ask the
//!    measurement what every follower sees, pass it through the sensor
//!    models (frame drops, latency), update each follower's neighbour
//!    tracks and its target point (6)–(7);
//! 2. `predict_targets` — between frames, hold the target features or
//!    integrate (10), as the scenario says;
//! 3. `control` — the torque (18) of every follower;
//! 4. `bookkeeping` — containment, hull and Theorem 1 statistics;
//! 5. `integrate` — one RK4 step of every true plant.

mod measurement;
mod rendered;
mod report;

pub use measurement::{
    AdapterInfo, Analytic, LossCause, Measured, Measurement, MeasurementSet, NeighbourMeasurement, RobotState,
    WorldSnapshot,
};
pub use rendered::{Rendered, loss_cause};
pub use report::{
    Ended, Event, EventKind, FollowerReport, FollowerSample, Interval, L2GainCheck, LossInterval, RunReport, Sample,
    SampleSink, Timing,
};

use std::collections::VecDeque;
use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::model::control::{ControlTerms, FollowerController, TargetFeedback};
use crate::model::dynamics::{NominalDynamics, Plant};
use crate::model::hull::{convex_hull, hull_contains};
use crate::model::kinematics;
use crate::model::stereo::{
    self, StereoObservation, features_of_point, image_jacobian, object_jacobian, robot_jacobian, triangulate,
};
use crate::scenario::{BetweenFrames, Scenario};

/// A neighbour as follower i tracks it.
#[derive(Debug, Clone)]
struct Track {
    robot: usize,
    weight: f64,
    /// Last observation and the neighbour's velocity (in the camera frame
    /// of that observation) with it.
    last: Option<(StereoObservation, Vector3<f64>)>,
    /// Velocity from measurements, for measurements that bring none.
    velocity: VelocityEstimator,
    /// Whether the neighbour is currently unseen (and since when).
    lost_since: Option<f64>,
    /// Why it was lost, as the event said.
    lost_cause: String,
    dropped: bool,
}

/// A neighbour's world velocity from its reconstructed positions: a
/// least-squares quadratic p(τ) = a + bτ + cτ² over the last `window`
/// seconds, τ = t − t_latest, and v = b, the slope at the latest frame.
/// A straight-line fit would be less noisy but report the velocity of the
/// window's middle, half a window late; the quadratic removes that lag for
/// smooth motion (measured on `paper`: containment error 1–2.5 mm with a
/// 0.5 s line, 0.1–0.6 mm with a 0.1 s line), at about four times the
/// noise of a line over the same window.
#[derive(Debug, Clone, Default)]
struct VelocityEstimator {
    history: VecDeque<(f64, Vector3<f64>)>,
}

impl VelocityEstimator {
    fn update(&mut self, t: f64, p: Vector3<f64>, window: f64) -> Vector3<f64> {
        self.history.push_back((t, p));
        while self.history.front().is_some_and(|(t0, _)| t - t0 > window + 1e-9) {
            self.history.pop_front();
        }
        // Until half a window of measurements is in, a slope through a few
        // noisy positions would be mostly noise (two frames 10 ms apart
        // with 10 mm of depth noise: metres per second): no estimate yet.
        let n = self.history.len();
        let (t0, _) = self.history[0];
        let (t_last, p_last) = *self.history.back().expect("just pushed");
        if n < 3 || t_last - t0 < 0.5 * window {
            return Vector3::zeros();
        }
        // Normal equations of the quadratic in τ, per axis (shared matrix).
        let mut a = nalgebra::Matrix3::<f64>::zeros();
        let mut rhs = nalgebra::Matrix3::<f64>::zeros();
        for (ti, pi) in &self.history {
            let tau = ti - t_last;
            let basis = Vector3::new(1.0, tau, tau * tau);
            a += basis * basis.transpose();
            rhs += basis * (pi - p_last).transpose();
        }
        match a.try_inverse() {
            Some(inv) => (inv * rhs).row(1).transpose(),
            None => Vector3::zeros(),
        }
    }

    /// Forgets the history (after a loss, positions before it are stale).
    fn reset(&mut self) {
        self.history.clear();
    }
}

/// The target point of one follower as the controller holds it.
#[derive(Debug, Clone, Copy)]
struct Target {
    m: Vector3<f64>,
    velocity: Vector3<f64>,
}

struct FollowerRun {
    q: Vector2<f64>,
    qdot: Vector2<f64>,
    controller: FollowerController,
    tracks: Vec<Track>,
    target: Option<Target>,
    terms: Option<ControlTerms>,
    was_damped: bool,
    /// Since when the follower has had no target point (None: it has one,
    /// or no frame has arrived yet).
    blind_since: Option<f64>,
    /// Closed intervals of lost neighbours and of no target at all.
    losses: Vec<LossInterval>,
    blind: Vec<Interval>,
    // Statistics.
    max_e: f64,
    sum_e2_last_half: f64,
    frames_last_half: usize,
    lost: usize,
    dropped_frames: usize,
    damped_steps: usize,
    /// Control steps at which the projection ‖Ŵ‖ ≤ W_max acted.
    bounded_steps: usize,
    /// Last control step at which the tip was outside the leaders' hull.
    last_outside_step: Option<usize>,
    inside_now: bool,
    l2_lhs: f64,
    l2_omega: f64,
    l2_s0: Option<f64>,
    /// V at the first and the latest step, V̇ at the latest step, ∫ V̇ dt.
    v_first: Option<f64>,
    v_last: f64,
    v_dot_last: Option<f64>,
    v_dot_integral: f64,
    /// ‖Ŵ‖² before this step's adaptation.
    w_norm2_before: f64,
}

/// The world at time `t` of an analytic run of `scenario` (the state the
/// `render` command and the golden images show).
pub fn world_at(scenario: &Scenario, t: f64) -> Result<WorldSnapshot> {
    if t == 0.0 {
        return Ok(Simulation::new(scenario).snapshot(0.0));
    }
    let mut sc = scenario.clone();
    sc.set_duration(t)?;
    Ok(run(&sc, &mut Analytic::new(sc.seed), &mut Discard)?.final_world)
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
    m_d: Vector3<f64>,
    followers: Vec<FollowerRun>,
    leader_q: Vec<Vector2<f64>>,
    pending: VecDeque<MeasurementSet>,
    drop_rng: ChaCha8Rng,
    events: Vec<Event>,
    /// Events already handed to the sink.
    forwarded: usize,
    camera_frames: usize,
    /// Control steps integrated: the state is at steps_done · dt.
    steps_done: usize,
}

impl<'s> Simulation<'s> {
    pub fn new(scenario: &'s Scenario) -> Self {
        let followers = scenario
            .followers
            .iter()
            .enumerate()
            .map(|(i, f)| FollowerRun {
                q: f.q0,
                qdot: Vector2::zeros(),
                controller: FollowerController::new(scenario.controller.clone(), f.q0),
                tracks: scenario
                    .graph
                    .neighbours(i)
                    .map(|(robot, weight)| Track {
                        robot,
                        weight,
                        last: None,
                        velocity: VelocityEstimator::default(),
                        lost_since: None,
                        lost_cause: String::new(),
                        dropped: false,
                    })
                    .collect(),
                target: None,
                terms: None,
                was_damped: false,
                blind_since: None,
                losses: Vec::new(),
                blind: Vec::new(),
                max_e: 0.0,
                sum_e2_last_half: 0.0,
                frames_last_half: 0,
                lost: 0,
                dropped_frames: 0,
                damped_steps: 0,
                bounded_steps: 0,
                last_outside_step: None,
                inside_now: false,
                l2_lhs: 0.0,
                l2_omega: 0.0,
                l2_s0: None,
                v_first: None,
                v_last: 0.0,
                v_dot_last: None,
                v_dot_integral: 0.0,
                w_norm2_before: 0.0,
            })
            .collect();
        let leader_q = scenario
            .leaders
            .iter()
            .map(|l| {
                l.trajectory
                    .joint_angles(&scenario.arm, 0.0)
                    .expect("validation checked the leaders' reach at t = 0")
            })
            .collect();
        let mut drop_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        drop_rng.set_stream(2);
        Self {
            scenario,
            model: NominalDynamics,
            plant: Plant { params: scenario.plant },
            m_d: scenario.desired_features(&scenario.controller_stereo()),
            followers,
            leader_q,
            pending: VecDeque::new(),
            drop_rng,
            events: Vec::new(),
            forwarded: 0,
            camera_frames: 0,
            steps_done: 0,
        }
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
            let t = k as f64 * sc.dt;
            let frame_due = next_frame as f64 / sc.camera_rate_hz <= t + 1e-6 * sc.dt;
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
                    self.sample(t, sink)?;
                }
                break;
            }
            self.control(t)?;
            self.bookkeeping(t, k);
            if frame_due {
                self.sample(t, sink)?;
            }
            for e in &self.events[self.forwarded..] {
                sink.event(e)?;
            }
            self.forwarded = self.events.len();
            self.integrate(t)?;
            self.steps_done = k + 1;
        }
        Ok(())
    }

    fn leader_tips(&self, t: f64) -> Vec<Vector2<f64>> {
        self.scenario.leaders.iter().map(|l| l.trajectory.tip(t)).collect()
    }

    fn snapshot(&mut self, t: f64) -> WorldSnapshot {
        let sc = self.scenario;
        for (l, q) in sc.leaders.iter().zip(self.leader_q.iter_mut()) {
            // The trajectory was checked against the arm's reach at
            // validation; between those samples keep the last solution.
            if let Ok(new_q) = l.trajectory.joint_angles(&sc.arm, t) {
                *q = new_q;
            }
        }
        let followers: Vec<_> = self.followers.iter().map(|f| (f.q, f.qdot)).collect();
        WorldSnapshot::new(sc, t, &followers, &self.leader_q)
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
        let latency = sc.noise.latency_frames as usize;
        let max = measurement.max_in_flight().max(1);
        let keep = if sc.render.pipelined { latency.min(max - 1) } else { 0 };
        while measurement.in_flight() >= max {
            self.collect_frame(measurement, sink)?;
        }
        let world = self.snapshot(t);
        measurement.submit(sc, world)?;
        while measurement.in_flight() > keep {
            self.collect_frame(measurement, sink)?;
        }
        if self.pending.len() + measurement.in_flight() <= latency {
            return Ok(());
        }
        let set = self
            .pending
            .pop_front()
            .expect("the frame taken L frames ago is collected");
        for i in 0..self.followers.len() {
            if self.scenario.noise.drop_prob > 0.0 && self.drop_rng.random::<f64>() < self.scenario.noise.drop_prob {
                let f = &mut self.followers[i];
                f.dropped_frames += 1;
                f.lost += f.tracks.len();
                self.events.push(Event {
                    t,
                    follower: self.scenario.followers[i].id.clone(),
                    kind: EventKind::FrameDropped,
                    detail: format!("frame of t = {:.3} s lost", set.t),
                });
                continue;
            }
            self.update_tracks(i, t, set.t, &set.followers[i], &set.cameras);
            self.update_target(i, t);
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
        self.pending.push_back(set);
        Ok(())
    }

    /// `t` is now (when events happen), `taken` the time the frame was
    /// taken (what the hold time of a lost neighbour is measured in).
    fn update_tracks(
        &mut self,
        i: usize,
        t: f64,
        taken: f64,
        seen: &[NeighbourMeasurement],
        cameras: &[kinematics::CameraPose],
    ) {
        let sc = self.scenario;
        let stereo = sc.controller_stereo();
        let window = sc.velocity_window_s;
        let id = &sc.followers[i].id;
        let f = &mut self.followers[i];
        for (track, nm) in f.tracks.iter_mut().zip(seen) {
            debug_assert_eq!(track.robot, nm.robot);
            let name = sc.robot_id(track.robot);
            match nm.observation {
                Ok(obs) => {
                    let velocity = match nm.velocity_cam {
                        Some(v) => v,
                        None => {
                            let pose = &cameras[i];
                            let c = triangulate(&stereo, &obs.features());
                            let p_world = pose.cam_from_world.transpose() * c + pose.origin;
                            pose.rotate_to_camera(&track.velocity.update(taken, p_world, window))
                        }
                    };
                    if let Some(since) = track.lost_since.take() {
                        f.losses.push(LossInterval {
                            neighbour: name.to_string(),
                            from_s: since,
                            to_s: Some(taken),
                            duration_s: taken - since,
                            cause: std::mem::take(&mut track.lost_cause),
                        });
                        self.events.push(Event {
                            t,
                            follower: id.clone(),
                            kind: EventKind::NeighbourRecovered,
                            detail: format!("{name} seen again"),
                        });
                    }
                    track.dropped = false;
                    track.last = Some((obs, velocity));
                }
                Err(why) => {
                    f.lost += 1;
                    if track.lost_since.is_none() {
                        track.lost_since = Some(taken);
                        track.velocity.reset();
                        track.lost_cause = match nm.ground_truth {
                            Some(LossCause::Occluded { by }) => {
                                format!("{why} (ground truth: occluded by {})", sc.robot_id(by))
                            }
                            Some(cause) => format!("{why} (ground truth: {cause})"),
                            None => why.to_string(),
                        };
                        self.events.push(Event {
                            t,
                            follower: id.clone(),
                            kind: EventKind::NeighbourLost,
                            detail: format!("{name} {}", track.lost_cause),
                        });
                    }
                    let since = track.lost_since.expect("set above");
                    if !track.dropped && taken - since > sc.lost_hold_s {
                        track.dropped = true;
                        self.events.push(Event {
                            t,
                            follower: id.clone(),
                            kind: EventKind::NeighbourDropped,
                            detail: format!("{name} lost for {:.3} s, dropped from the target point", taken - since),
                        });
                    }
                }
            }
        }
    }

    /// (6)–(7): the target point from the current tracks, triangulated with
    /// the controller's f̂ and B̂.
    fn update_target(&mut self, i: usize, t: f64) {
        let stereo = self.scenario.controller_stereo();
        let f = &mut self.followers[i];
        let usable = || {
            f.tracks
                .iter()
                .filter(|tr| !tr.dropped)
                .filter_map(|tr| tr.last.map(|(obs, v)| (tr.weight, obs, v)))
        };
        let point = stereo::target_point(usable().map(|(w, obs, _)| (w, triangulate(&stereo, &obs.features()))));
        let velocity = stereo::target_point(usable().map(|(w, _, v)| (w, v)));
        f.target = match (point, velocity) {
            (Some(c), Some(v)) => Some(Target {
                m: features_of_point(&stereo, &c),
                velocity: v,
            }),
            _ => None,
        };
        let id = &self.scenario.followers[i].id;
        match (f.target.is_some(), f.blind_since) {
            (false, None) => {
                f.blind_since = Some(t);
                self.events.push(Event {
                    t,
                    follower: id.clone(),
                    kind: EventKind::NoTarget,
                    detail: "no neighbour in view: holding the joint position".into(),
                });
            }
            (true, Some(since)) => {
                f.blind_since = None;
                f.blind.push(Interval {
                    from_s: since,
                    to_s: Some(t),
                    duration_s: t - since,
                });
                self.events.push(Event {
                    t,
                    follower: id.clone(),
                    kind: EventKind::TargetRegained,
                    detail: format!("a target point again after {:.3} s without one", t - since),
                });
            }
            _ => {}
        }
    }

    /// Stage 2: between frames, hold or predict the target features.
    fn predict_targets(&mut self) {
        if self.scenario.between_frames != BetweenFrames::Predict {
            return;
        }
        let sc = self.scenario;
        let stereo = sc.controller_stereo();
        for f in &mut self.followers {
            if let Some(target) = &mut f.target {
                let j = robot_jacobian(
                    &image_jacobian(&stereo, &target.m),
                    &kinematics::camera_twist_jacobian(&sc.arm, &sc.mount, &f.q),
                );
                let mdot = j * f.qdot + object_jacobian(&stereo, &target.m) * target.velocity;
                target.m += mdot * sc.dt;
            }
        }
    }

    /// Stage 3: the torque (18) of every follower.
    fn control(&mut self, t: f64) -> Result<()> {
        let sc = self.scenario;
        let stereo = sc.controller_stereo();
        for (i, f) in self.followers.iter_mut().enumerate() {
            let feedback = f.target.map(|target| TargetFeedback {
                m: target.m,
                robot_jacobian: robot_jacobian(
                    &image_jacobian(&stereo, &target.m),
                    &kinematics::camera_twist_jacobian(&sc.arm, &sc.mount, &f.q),
                ),
                object_jacobian: object_jacobian(&stereo, &target.m),
                target_velocity: target.velocity,
            });
            let mut terms = f
                .controller
                .step(&self.model, &f.q, &f.qdot, &self.m_d, feedback.as_ref(), sc.dt);
            if i == 0 && sc.inject_nan_at.is_some_and(|at| t >= at) {
                terms.tau[0] = f64::NAN;
            }
            check_finite(&sc.followers[i].id, t, "torque τ", terms.tau.as_slice())?;
            if terms.damped != f.was_damped {
                self.events.push(Event {
                    t,
                    follower: sc.followers[i].id.clone(),
                    kind: if terms.damped {
                        EventKind::DampingOn
                    } else {
                        EventKind::DampingOff
                    },
                    detail: format!("smallest singular value of J_i = {:.3} px/rad", terms.s_min),
                });
                f.was_damped = terms.damped;
            }
            if terms.weights_bounded {
                if f.bounded_steps == 0 {
                    self.events.push(Event {
                        t,
                        follower: sc.followers[i].id.clone(),
                        kind: EventKind::WeightBound,
                        detail: format!(
                            "‖Ŵ‖ reached its bound {} (rbf_weight_bound): adaptation projected from now on",
                            sc.controller.rbf.weight_bound
                        ),
                    });
                }
                f.bounded_steps += 1;
            }
            f.terms = Some(terms);
        }
        Ok(())
    }

    /// Stage 4: statistics (image error, hull membership, Theorem 1).
    fn bookkeeping(&mut self, t: f64, step: usize) {
        let sc = self.scenario;
        let hull = convex_hull(&self.leader_tips(t));
        let half = step >= sc.control_steps() / 2;
        let gamma2 = sc.controller.gamma * sc.controller.gamma;
        let kv = sc.controller.kv;
        for (spec, f) in sc.followers.iter().zip(self.followers.iter_mut()) {
            let terms = f.terms.as_ref().expect("control ran this step");
            if f.target.is_some() {
                let e = terms.e.norm();
                f.max_e = f.max_e.max(e);
                if half {
                    f.sum_e2_last_half += e * e;
                    f.frames_last_half += 1;
                }
            }
            if terms.damped {
                f.damped_steps += 1;
            }
            let tip = kinematics::tip(&sc.arm, &spec.base, &f.q);
            f.inside_now = hull_contains(&hull, &tip);
            if !f.inside_now {
                f.last_outside_step = Some(step);
            }
            // ω = (M − M̂) q̈_r + (C − Ĉ) q̇_r + (G − Ĝ) + d + τ_d (Theorem 1).
            let omega = (self.plant.mass_matrix(&f.q) - self.model.mass_matrix(&f.q)) * terms.qddot_r
                + (self.plant.coriolis(&f.q, &f.qdot) - self.model.coriolis(&f.q, &f.qdot)) * terms.qdot_r
                + (self.plant.gravity(&f.q) - self.model.gravity(&f.q))
                + self.plant.friction(&f.qdot)
                + self.plant.disturbance(t);
            let s = &terms.s;
            let s_m_s = (s.transpose() * self.plant.mass_matrix(&f.q) * s)[0];
            f.l2_lhs += 2.0 * kv * s.norm_squared() * sc.dt;
            f.l2_omega += gamma2 * omega.norm_squared() * sc.dt;
            f.l2_s0.get_or_insert(s_m_s);
            // Lyapunov balance of (20)–(22), trapezoidal in time.
            let eta = sc.controller.rbf.eta;
            let w_term = if eta > 0.0 { f.w_norm2_before / (2.0 * eta) } else { 0.0 };
            f.v_last = 0.5 * s_m_s + w_term;
            f.v_first.get_or_insert(f.v_last);
            let v_dot = -(kv + 0.5 / gamma2) * s.norm_squared() - s.dot(&omega);
            if let Some(prev) = f.v_dot_last {
                f.v_dot_integral += 0.5 * (prev + v_dot) * sc.dt;
            }
            f.v_dot_last = Some(v_dot);
            f.w_norm2_before = f.controller.network().weight_norm().powi(2);
        }
    }

    /// Stage 5: one RK4 step of every true plant, τ held.
    fn integrate(&mut self, t: f64) -> Result<()> {
        let sc = self.scenario;
        for (spec, f) in sc.followers.iter().zip(self.followers.iter_mut()) {
            let tau = f.terms.as_ref().expect("control ran this step").tau;
            let (q, qdot) = self.plant.rk4_step(t, sc.dt, &f.q, &f.qdot, &tau);
            check_finite(&spec.id, t + sc.dt, "joint angles q", q.as_slice())?;
            check_finite(&spec.id, t + sc.dt, "joint velocities q̇", qdot.as_slice())?;
            f.q = q;
            f.qdot = qdot;
        }
        Ok(())
    }

    fn sample(&self, t: f64, sink: &mut dyn SampleSink) -> Result<()> {
        let sc = self.scenario;
        let leader_tips = self.leader_tips(t);
        let targets = self.scenario.graph.containment_targets(&leader_tips);
        let followers: Vec<FollowerSample> = sc
            .followers
            .iter()
            .zip(&self.followers)
            .zip(&targets)
            .map(|((spec, f), target)| {
                let tip = kinematics::tip(&sc.arm, &spec.base, &f.q);
                let terms = f.terms.as_ref();
                let m = f.target.map_or(Vector3::repeat(f64::NAN), |t| t.m);
                FollowerSample {
                    q: f.q,
                    qdot: f.qdot,
                    tau: terms.map_or(Vector2::zeros(), |c| c.tau),
                    tip,
                    e: if f.target.is_some() {
                        self.m_d - m
                    } else {
                        Vector3::zeros()
                    },
                    m,
                    s: terms.map_or(Vector2::zeros(), |c| c.s),
                    v_o: f.target.map_or(Vector3::repeat(f64::NAN), |t| t.velocity),
                    containment_error: (tip - target).norm(),
                    rbf_weight_norm: f.controller.network().weight_norm(),
                }
            })
            .collect();
        sink.sample(&Sample {
            t,
            followers: &followers,
            leader_tips: &leader_tips,
        })
    }

    fn report(mut self, measurement: &dyn Measurement, wall_s: f64) -> RunReport {
        let sc = self.scenario;
        let t_end = self.steps_done as f64 * sc.dt;
        let final_world = self.snapshot(t_end);
        let leader_tips = self.leader_tips(t_end);
        let targets = self.scenario.graph.containment_targets(&leader_tips);
        let followers = sc
            .followers
            .iter()
            .zip(&self.followers)
            .zip(&targets)
            .map(|((spec, f), target)| {
                let tip = kinematics::tip(&sc.arm, &spec.base, &f.q);
                let (final_e, final_sigma) = match f.target {
                    Some(t) => ((self.m_d - t.m).norm(), t.m[2]),
                    None => (f64::NAN, f64::NAN),
                };
                FollowerReport {
                    id: spec.id.clone(),
                    final_position: tip.into(),
                    containment_target: (*target).into(),
                    final_containment_error_m: (tip - target).norm(),
                    hull_entry_time_s: if f.inside_now {
                        Some(f.last_outside_step.map_or(0.0, |k| (k + 1) as f64 * sc.dt))
                    } else {
                        None
                    },
                    final_image_error_px: final_e,
                    max_image_error_px: f.max_e.max(if final_e.is_finite() { final_e } else { 0.0 }),
                    rms_image_error_last_half_px: if f.frames_last_half > 0 {
                        (f.sum_e2_last_half / f.frames_last_half as f64).sqrt()
                    } else {
                        f64::NAN
                    },
                    final_sigma_px: final_sigma,
                    lost_measurements: f.lost,
                    dropped_frames: f.dropped_frames,
                    damped_steps: f.damped_steps,
                    rbf_bounded_steps: f.bounded_steps,
                    l2_gain: L2GainCheck {
                        lhs: f.l2_lhs,
                        rhs: f.l2_omega + f.l2_s0.unwrap_or(0.0),
                        lyapunov_change: f.v_last - f.v_first.unwrap_or(0.0),
                        lyapunov_rate_integral: f.v_dot_integral,
                    },
                    final_rbf_weight_norm: f.controller.network().weight_norm(),
                    losses: losses_of(sc, f, t_end),
                    blind: f
                        .blind
                        .iter()
                        .cloned()
                        .chain(f.blind_since.map(|since| Interval {
                            from_s: since,
                            to_s: None,
                            duration_s: t_end - since,
                        }))
                        .collect(),
                }
            })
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
            measure: measurement.name(),
            ended_at_s: t_end,
            final_world,
        }
    }
}

/// A follower's losses, those still open at `t_end` included, in order of
/// when each began.
fn losses_of(sc: &Scenario, f: &FollowerRun, t_end: f64) -> Vec<LossInterval> {
    let open = f.tracks.iter().filter_map(|tr| {
        tr.lost_since.map(|since| LossInterval {
            neighbour: sc.robot_id(tr.robot).to_string(),
            from_s: since,
            to_s: None,
            duration_s: t_end - since,
            cause: tr.lost_cause.clone(),
        })
    });
    let mut losses: Vec<LossInterval> = f.losses.iter().cloned().chain(open).collect();
    losses.sort_by(|a, b| a.from_s.total_cmp(&b.from_s));
    losses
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
