//! Stage 4 of a control step and what a run hands out: every step's
//! statistics (image error, hull membership, Theorem 1), every camera
//! frame's metrics against the ground truth (estimates, steady state,
//! closest approaches, path crossings) and time-series row, and the
//! report at the end.

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};

use super::command::model_error;
use super::stats::{self, Gains, StepRecord};
use super::steady::FrameRecord;
use super::{
    EstimateSample, FollowerSample, Measurement, PairApproach, RunReport, Sample, SampleSink, Simulation, Timing,
};
use crate::control::Reference;
use crate::error::Result;
use crate::model::hull::{convex_hull, hull_contains};
use crate::model::kinematics;

impl Simulation {
    /// Stage 4: statistics (image error, hull membership, Theorem 1).
    pub(super) fn bookkeeping(&mut self, t: f64, step: usize) {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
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

    /// At a camera frame: every follower's estimates against their truth
    /// and its steady-state statistics, and every robot's tip into the
    /// closest-approach and path-crossing metrics. Returns the leaders'
    /// tips and the followers' containment targets then.
    pub(super) fn frame_metrics(&mut self, t: f64) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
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
    pub(super) fn sample(
        &self,
        t: f64,
        leader_tips: &[Vector2<f64>],
        targets: &[Vector2<f64>],
        sink: &mut dyn SampleSink,
    ) -> Result<()> {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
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

    pub(super) fn report(mut self, measurement: &dyn Measurement, wall_s: f64) -> RunReport {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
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
