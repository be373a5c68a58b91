//! Control laws behind one interface: what a follower really has at a
//! control step goes in ([`Observation`]), a command to its joints comes
//! out ([`Command`]). The loop (`crate::sim`) knows only the
//! [`Controller`] trait; the paper's law is one implementation among the
//! baselines a visual-servo paper compares against.
//!
//! The ground truth never reaches a law, with one declared exception: the
//! `oracle` law is handed the true model error ω (Theorem 1): what a
//! perfect approximator of it would give, a bound on the network's error
//! without noise only (under centroid jitter the measurement sets the
//! floor, and tuned laws fall within each other's intervals of it:
//! docs/results.md, *Control laws*).

mod laws;

pub use laws::{ComputedTorque, Kinematic, Oracle, Paper, PdGravity, SmcIntegral, build};

use nalgebra::{Vector2, Vector3};

pub use crate::model::control::{ModelError, Reference, TargetFeedback};
use crate::model::dynamics::NominalDynamics;
use crate::model::stereo::StereoObservation;

/// A neighbour as the follower last measured it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourView {
    /// The neighbour's index among the scenario's robots (followers first).
    pub robot: usize,
    /// a_ij of the interaction graph.
    pub weight: f64,
    /// Its latest stereo features, px (held while lost, `None` before the
    /// first sighting).
    pub observation: Option<StereoObservation>,
    /// Whether it is unseen now.
    pub lost: bool,
}

/// Everything one follower has at one control step.
#[derive(Clone, Copy)]
pub struct Observation<'a> {
    /// Simulated time, s.
    pub t: f64,
    /// Control period, s.
    pub dt: f64,
    /// Joint angles and rates from the encoders, rad and rad/s.
    pub q: Vector2<f64>,
    pub qdot: Vector2<f64>,
    /// m_d, the desired features, px.
    pub m_d: Vector3<f64>,
    /// The target point (6)–(7) with J_i (10), J_o (5) and V_o; `None`
    /// while the follower sees none of its neighbours.
    pub target: Option<&'a TargetFeedback>,
    /// M̂, Ĉ, Ĝ.
    pub model: &'a NominalDynamics,
    /// Whether a camera frame arrived at this step.
    pub new_frame: bool,
    /// The neighbours' latest measurements and weights.
    pub neighbours: &'a [NeighbourView],
    /// ω, for the `oracle` law only (`None` for every other).
    pub model_error: Option<ModelError<'a>>,
}

/// What a law asks of the joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuation {
    /// A joint torque, N·m (through the actuators' limits to the plant).
    Torque(Vector2<f64>),
    /// Joint rates imposed exactly, rad/s (velocity-controlled joints, no
    /// dynamics).
    JointVelocity(Vector2<f64>),
}

/// A law's answer at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub actuation: Actuation,
    /// For laws built on (11)–(12), the servo reference of the step: it
    /// feeds the logs (s), the damping events and Theorem 1's check.
    pub servo: Option<Reference>,
    /// Whether the projection onto ‖Ŵ‖ ≤ W_max acted this step.
    pub weights_bounded: bool,
}

impl Command {
    /// A torque, N·m, and nothing else to report.
    pub fn torque(tau: Vector2<f64>) -> Self {
        Self {
            actuation: Actuation::Torque(tau),
            servo: None,
            weights_bounded: false,
        }
    }

    /// Joint rates imposed exactly, rad/s.
    pub fn joint_velocity(qdot: Vector2<f64>) -> Self {
        Self {
            actuation: Actuation::JointVelocity(qdot),
            ..Self::torque(Vector2::zeros())
        }
    }

    /// The same command with the step's servo reference.
    pub fn with_servo(self, reference: Reference) -> Self {
        Self {
            servo: Some(reference),
            ..self
        }
    }
}

/// One follower's control law. One instance per follower; object safe
/// and `Send`, so a run may hold any mix and a binding (Python) may wrap
/// one.
pub trait Controller: Send {
    /// The law's name, as in `[controller] law`.
    fn law(&self) -> &str;
    /// Names of the extra values the law logs at every step (the same at
    /// every step; the CLI's timeseries.csv has a column `F_<name>` for
    /// each of a built-in law's).
    fn diagnostic_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// The values of [`Controller::diagnostic_names`] now, in order (read
    /// at camera frames, when the time series is written).
    fn diagnostics(&self) -> Vec<f64> {
        Vec::new()
    }
    /// ‖Ŵ‖ of the law's network now (0 for a law without one).
    fn weight_norm(&self) -> f64 {
        0.0
    }
    /// Whether the law is given ω (only the oracle).
    fn needs_model_error(&self) -> bool {
        false
    }
    /// One control period.
    fn step(&mut self, obs: &Observation) -> Command;
}
