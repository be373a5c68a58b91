//! One follower in a run: its true joint state, its controller, what it
//! knows of its neighbours ([`Tracker`]), its statistics, and what it
//! reports — a row of the time series at every frame, its results at the
//! end.

use nalgebra::{Vector2, Vector3};

use super::estimation::EstimationStats;
use super::joints::JointSensor;
use super::metrics::{Crossings, Separation};
use super::report::EstimateSample;
use super::report::{ClosestApproach, FollowerReport, FollowerSample, PathCrossing};
use super::setpoint::{self, SetPoint};
use super::stats::FollowerStats;
use super::steady::SteadyStats;
use super::tracker::Tracker;
use crate::control::{self, Controller, Reference};
use crate::model::control::Law;
use crate::model::kinematics;
use crate::scenario::{Follower, Scenario};

/// One control step of a follower: what its law asked and what the
/// joints got.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Applied {
    /// The torque the plant gets (after the actuators' limits), N·m; zero
    /// for velocity-controlled joints.
    pub tau: Vector2<f64>,
    /// Joint rates imposed exactly (the `kinematic` law), rad/s.
    pub joint_velocity: Option<Vector2<f64>>,
    /// The law's servo reference, for laws built on (11)–(12).
    pub servo: Option<Reference>,
}

pub(super) struct FollowerRun {
    /// The true joint state.
    pub q: Vector2<f64>,
    pub qdot: Vector2<f64>,
    /// What its encoders read of it ([`FollowerRun::sensed`]).
    pub joints: JointSensor,
    pub controller: Box<dyn Controller>,
    pub tracker: Tracker,
    /// The desired features m_d.
    pub set_point: SetPoint,
    /// What the law commanded at the latest step and what the joints got
    /// (none before the first).
    pub applied: Option<Applied>,
    /// Whether J⁺ was damped at the latest step (for the on/off events).
    pub was_damped: bool,
    pub stats: FollowerStats,
    /// Over the scenario's window, at camera frames.
    pub steady: SteadyStats,
    /// The estimates against the truth, at camera frames (where the
    /// scenario names an estimator).
    pub estimation: EstimationStats,
    /// The estimates of the latest camera frame beside their truth.
    pub estimates: Vec<EstimateSample>,
}

impl FollowerRun {
    /// Follower `i` of `sc` at rest in its start configuration.
    pub fn new(sc: &Scenario, i: usize) -> Self {
        let q0 = sc.followers()[i].q0;
        Self {
            q: q0,
            qdot: Vector2::zeros(),
            joints: JointSensor::new(sc.plant().encoders, sc.seed(), i),
            controller: control::build(sc.followers()[i].law, sc.controller(), q0),
            tracker: Tracker::new(sc.graph(), i, &mut |_| {
                crate::estimate::build(sc.followers()[i].estimator, sc.estimator_params())
            }),
            set_point: SetPoint::new(
                sc.desired(),
                sc.desired_features(&sc.belief().stereo),
                setpoint::teach_frames(sc.camera_rate_hz()),
                Some(sc.expected_own_area()),
            ),
            applied: None,
            was_damped: false,
            stats: FollowerStats::default(),
            steady: SteadyStats::new(sc.metrics_window()),
            estimation: EstimationStats::default(),
            estimates: Vec::new(),
        }
    }

    /// (q, q̇) as the follower knows them: through its encoders.
    pub fn sensed(&self) -> (Vector2<f64>, Vector2<f64>) {
        self.joints.sensed(&self.q, &self.qdot)
    }

    /// This follower's row of the time series; `target` is its
    /// containment target −(L1⁻¹L2 ⊗ I) x_L now, `true_e` its true image
    /// error.
    pub fn sample(
        &self,
        sc: &Scenario,
        spec: &Follower,
        target: &Vector2<f64>,
        true_e: Vector3<f64>,
    ) -> FollowerSample {
        let m_d = self.set_point.m_d();
        let tip = kinematics::tip(sc.arm(), &spec.base, &self.q);
        let applied = self.applied.as_ref();
        let seen = self.tracker.target();
        let m = seen.map_or(Vector3::repeat(f64::NAN), |t| t.m);
        // What the controller had: the encoders' readings where there are.
        let (q, qdot) = self.sensed();
        FollowerSample {
            q,
            qdot,
            tau: applied.map_or(Vector2::zeros(), |c| c.tau),
            tip,
            e: if seen.is_some() { m_d - m } else { Vector3::zeros() },
            m,
            m_d,
            s: applied.and_then(|c| c.servo).map_or(Vector2::zeros(), |c| c.s),
            v_o: seen.map_or(Vector3::repeat(f64::NAN), |t| t.velocity),
            containment_error: (tip - target).norm(),
            true_e,
            rbf_weight_norm: self.controller.weight_norm(),
            diagnostics: self.controller.diagnostics(),
            estimates: self.estimates.clone(),
        }
    }

    /// Follower `i`'s results at the end of the run, `t_end`, with the
    /// run-wide metrics that concern it; `departures` is how the run
    /// differs from Theorem 1's loop.
    #[allow(clippy::too_many_arguments)]
    pub fn report(
        &self,
        sc: &Scenario,
        i: usize,
        target: &Vector2<f64>,
        t_end: f64,
        separation: &Separation,
        crossings: &Crossings,
        departures: &[&'static str],
    ) -> FollowerReport {
        let spec = &sc.followers()[i];
        let m_d = self.set_point.m_d();
        let tip = kinematics::tip(sc.arm(), &spec.base, &self.q);
        let (final_e, final_sigma) = match self.tracker.target() {
            Some(t) => ((m_d - t.m).norm(), t.m[2]),
            None => (f64::NAN, f64::NAN),
        };
        FollowerReport {
            id: spec.id.clone(),
            law: self.controller.law().to_string(),
            final_position: tip.into(),
            containment_target: (*target).into(),
            final_containment_error_m: (tip - target).norm(),
            hull_entry_time_s: self.stats.hull_entry_time_s(sc.dt()),
            final_image_error_px: final_e,
            max_image_error_px: self.stats.max_image_error_px(final_e),
            rms_image_error_last_half_px: self.stats.rms_image_error_last_half_px(),
            steady: self.steady.result(t_end),
            final_sigma_px: final_sigma,
            lost_measurements: self.tracker.lost,
            dropped_frames: self.tracker.dropped_frames,
            damped_steps: self.stats.damped_steps,
            rbf_bounded_steps: self.stats.bounded_steps,
            l2_gain: (self.controller.law() == Law::Paper.name()).then(|| {
                let mut departures = departures.to_vec();
                if self.tracker.lost > 0 {
                    departures.push("neighbours lost from sight");
                }
                if self.stats.saturated_steps > 0 {
                    departures.push("torque saturated");
                }
                self.stats.l2_gain(departures)
            }),
            final_rbf_weight_norm: self.controller.weight_norm(),
            losses: self.tracker.losses(sc, t_end),
            blind: self.tracker.blind(t_end),
            image_settling_time_s: self.steady.settling_time_s(),
            control_effort: self.stats.control_effort(),
            peak_torque_nm: self.stats.peak_torque_nm(),
            torque_variation_nm: self.stats.torque_variation_nm(),
            saturated_steps: self.stats.saturated_steps,
            desired_features_px: m_d.into(),
            set_point_teachings: self.set_point.teachings,
            own_marker_hidden_frames: self.set_point.hidden_frames,
            estimation: sc
                .logs_estimates()
                .then(|| self.estimation.result(self.tracker.estimator_name().unwrap_or("none"))),
            min_distance: separation.of_follower(i).map(|a| ClosestApproach {
                robot: sc.robot_id(a.robots[1]).to_string(),
                distance_m: a.distance,
                t_s: a.t,
            }),
            path_crossings: crossings
                .found()
                .iter()
                .filter_map(|c| {
                    let me = c.followers.iter().position(|&f| f == i)?;
                    Some(PathCrossing {
                        with: sc.robot_id(c.followers[1 - me]).to_string(),
                        at: c.at.into(),
                        t_s: c.t[me],
                        other_t_s: c.t[1 - me],
                    })
                })
                .collect(),
        }
    }
}
