//! Stages 1 and 2 of a control step: at a camera frame, the world's
//! snapshot measured through the [`Measurement`] seam, passed through the
//! sensor models (frame drops, latency) into every follower's neighbour
//! tracks, target point and set-point; between frames, the target
//! features held or predicted by (10).

use std::sync::Arc;

use nalgebra::Vector2;
use rand::Rng;

use super::truth::FrameTruth;
use super::{Event, EventKind, Measured, Measurement, SampleSink, Simulation, setpoint};
use crate::error::Result;
use crate::model::kinematics::{self, CameraPose};
use crate::model::stereo::{image_jacobian, object_jacobian, robot_jacobian};
use crate::scenario::{Belief, BetweenFrames, Desired, Feedback, Scenario};
use crate::world::{PeakSpeeds, WorldSnapshot};

impl Simulation {
    pub(super) fn snapshot(&mut self, t: f64) -> WorldSnapshot {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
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
    pub(super) fn track_peak_speeds(&mut self) {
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
    pub(super) fn camera_frame(
        &mut self,
        t: f64,
        measurement: &mut dyn Measurement,
        sink: &mut dyn SampleSink,
    ) -> Result<()> {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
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
        // Where each follower believes its camera is as the frame is taken
        // (its encoders' angles through its believed geometry): what it
        // places the frame's measurements in the world by.
        let believed = (self.followers.iter().enumerate())
            .map(|(i, f)| believed_pose(sc, i, &f.sensed().0))
            .collect();
        self.beliefs_in_flight.push_back(believed);
        measurement.submit(sc, world)?;
        while measurement.in_flight() > keep {
            self.collect_frame(measurement, sink)?;
        }
        if self.pending.len() + measurement.in_flight() <= latency {
            return Ok(());
        }
        let (set, truth, believed) = self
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
            let pose_now = believed_pose(sc, i, &f.sensed().0);
            f.tracker.update(
                sc,
                i,
                t,
                set.t,
                &set.followers[i],
                seen_truth,
                &believed[i],
                &pose_now,
                &mut self.events,
            );
            if let Some(tr) = &truth {
                f.set_point.set_true(tr.own[i]);
            }
            let detail = match f.set_point.update(set.own[i].as_ref()) {
                setpoint::Taught::No => None,
                setpoint::Taught::First => Some(format!(
                    "the median of the own marker's first {n} whole frames (the model m_d held until now), reached over {n} frames",
                    n = f.set_point.frames()
                )),
                setpoint::Taught::Covered { covered_frames } => Some(format!(
                    "the median of the own marker's {n} least covered frames ({covered_frames} of them partly hidden) after {p} s of frames without {n} whole ones (the model m_d held until now), reached over {n} frames",
                    n = f.set_point.frames(),
                    p = setpoint::TEACH_PATIENCE as f64 * setpoint::TEACH_S,
                )),
                setpoint::Taught::Again { moved_px } => Some(format!(
                    "again: the median of the own marker's view moved by {moved_px:.2} px for two blocks of {n} frames, reached over {n} frames",
                    n = f.set_point.frames()
                )),
            };
            if let Some(detail) = detail {
                let m_d = f.set_point.target();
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
    pub(super) fn collect_frame(&mut self, measurement: &mut dyn Measurement, sink: &mut dyn SampleSink) -> Result<()> {
        let Measured { world, set } = measurement
            .collect(&self.scenario)?
            .expect("collect_frame with a frame in flight");
        sink.camera_frame(self.camera_frames, &world, &set, measurement.images())?;
        self.camera_frames += 1;
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
        let wanted = sc.feedback() == Feedback::True
            || sc.desired() == Desired::True
            || self.followers.iter().any(|f| f.tracker.needs_truth());
        let truth = wanted.then(|| FrameTruth::of(sc, &world));
        let believed = self
            .beliefs_in_flight
            .pop_front()
            .expect("a frame in flight was submitted with its beliefs");
        self.pending.push_back((set, truth, believed));
        Ok(())
    }

    /// Stage 2: between frames, hold or predict the target features.
    pub(super) fn predict_targets(&mut self) {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
        if sc.between_frames() != BetweenFrames::Predict {
            return;
        }
        let Belief { stereo, arm, mount, .. } = *sc.belief();
        for f in &mut self.followers {
            let (q, qdot) = f.sensed();
            if let Some(target) = f.tracker.target_mut() {
                let j = robot_jacobian(
                    &image_jacobian(&stereo, &target.m),
                    &kinematics::camera_twist_jacobian(&arm, &mount, &q),
                );
                let mdot = j * qdot + object_jacobian(&stereo, &target.m) * target.velocity;
                target.m += mdot * sc.dt();
            }
        }
    }
}

/// Follower `i`'s left camera pose as it believes it at its (sensed)
/// joint angles `q`: through `[noise] link_length_scale` and
/// `camera_offset_error_m` (the truth without them).
fn believed_pose(sc: &Scenario, i: usize, q: &Vector2<f64>) -> CameraPose {
    kinematics::left_camera_pose(&sc.belief().arm, &sc.belief().mount, &sc.followers()[i].base, q)
}
