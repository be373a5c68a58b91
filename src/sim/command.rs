//! Stage 3 of a control step: every follower's law, known only through
//! the [`Controller`](crate::control::Controller) trait, called with what
//! the follower has ([`Observation`]); its command checked (a panic or a
//! non-finite output is the law's failure, named) and passed through the
//! actuators' limits, with the events a saturation, the damping of a
//! singular J_i or the weights' bound raise.

use std::sync::Arc;

use nalgebra::Vector2;

use super::follower::Applied;
use super::{Event, EventKind, Simulation};
use crate::control::{Actuation, ModelError, Observation, TargetFeedback};
use crate::error::{Error, Result};
use crate::model::dynamics::{NominalDynamics, Plant, actuate};
use crate::model::kinematics;
use crate::model::stereo::{image_jacobian, object_jacobian, robot_jacobian};
use crate::scenario::Belief;

impl Simulation {
    /// Stage 3: every follower's law, given what the follower has
    /// ([`Observation`]); its command through the actuators' limits.
    pub(super) fn control(&mut self, t: f64, new_frame: bool) -> Result<()> {
        let sc = Arc::clone(&self.scenario);
        let sc = &*sc;
        let Belief { stereo, arm, mount, .. } = *sc.belief();
        let (plant, model) = (&self.plant, &self.model);
        for (i, f) in self.followers.iter_mut().enumerate() {
            // The law has the encoders' (q, q̇); the oracle's ω is the
            // truth's, by definition.
            let (q, qdot) = f.sensed();
            let feedback = f.tracker.target().map(|target| TargetFeedback {
                m: target.m,
                robot_jacobian: robot_jacobian(
                    &image_jacobian(&stereo, &target.m),
                    &kinematics::camera_twist_jacobian(&arm, &mount, &q),
                ),
                object_jacobian: object_jacobian(&stereo, &target.m),
                target_velocity: target.velocity,
            });
            let m_d = f.set_point.m_d();
            let (true_q, true_qdot) = (f.q, f.qdot);
            let omega = |qdot_r: &Vector2<f64>, qddot_r: &Vector2<f64>| {
                model_error(plant, model, t, &true_q, &true_qdot, qdot_r, qddot_r)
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
}

/// ω of Theorem 1 for follower state (q, q̇) at time t and a given q̇_r,
/// q̈_r: (M − M̂) q̈_r + (C − Ĉ) q̇_r + (G − Ĝ) + d + τ_d.
pub(super) fn model_error(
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
