//! The built-in laws. Each is a [`Controller`]; those built on the
//! sliding surface share [`ServoReference`] for q̇_r (12), q̈_r and s (11).

use nalgebra::Vector2;

use super::{Command, Controller, Observation};
use crate::model::control::{ControlTerms, ControllerParams, FollowerController, Law, ServoReference, torque};

/// The law `law` for a follower starting at `q0`, with `params`' gains.
pub fn build(law: Law, params: &ControllerParams, q0: Vector2<f64>) -> Box<dyn Controller> {
    match law {
        Law::Paper => Box::new(Paper::new(params.clone(), q0)),
        Law::Oracle => Box::new(Oracle(Paper::new(params.clone(), q0))),
        Law::SmcIntegral => Box::new(SmcIntegral::new(params)),
        Law::ComputedTorque => Box::new(ComputedTorque::new(params)),
        Law::PdGravity => Box::new(PdGravity::new(params)),
        Law::Kinematic => Box::new(Kinematic::new(params)),
    }
}

fn reference_of(params: &ControllerParams) -> ServoReference {
    ServoReference::new(params.lambda, params.damping, params.accel_filter_s)
}

/// `paper`: (11)–(18) — the sliding surface, the RBF compensation Ŵᵀ Ψ
/// adapted by (17), the L2 robust term −s/(2γ²) and K_v s.
#[derive(Debug, Clone)]
pub struct Paper(FollowerController);

impl Paper {
    pub fn new(params: ControllerParams, q0: Vector2<f64>) -> Self {
        Self(FollowerController::new(params, q0))
    }

    fn command(terms: ControlTerms) -> Command {
        Command {
            weights_bounded: terms.weights_bounded,
            ..Command::torque(terms.tau).with_servo(terms.reference)
        }
    }
}

impl Controller for Paper {
    fn law(&self) -> &str {
        Law::Paper.name()
    }

    fn weight_norm(&self) -> f64 {
        self.0.network().weight_norm()
    }

    fn step(&mut self, obs: &Observation) -> Command {
        Self::command(self.0.step(obs.model, &obs.q, &obs.qdot, &obs.m_d, obs.target, obs.dt))
    }
}

/// `oracle`: (18) with the true ω in place of Ŵᵀ Ψ — what a perfect
/// approximator would give: a bound for a learnt compensation without
/// noise (under noise the measurement sets the floor; docs/results.md).
#[derive(Debug, Clone)]
pub struct Oracle(Paper);

impl Controller for Oracle {
    fn law(&self) -> &str {
        Law::Oracle.name()
    }

    fn needs_model_error(&self) -> bool {
        true
    }

    fn weight_norm(&self) -> f64 {
        self.0.weight_norm()
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let omega = obs.model_error.expect("the loop gives the oracle ω");
        let terms = self
            .0
            .0
            .step_with(obs.model, &obs.q, &obs.qdot, &obs.m_d, obs.target, obs.dt, Some(omega));
        Paper::command(terms)
    }
}

/// `smc_integral`: the paper's surface and robust terms with an integral
/// K_i ∫s dt in place of the network, τ = M̂ q̈_r + Ĉ q̇_r + Ĝ − K_i ∫s dt
/// − s/(2γ²) − K_v s. The RBF with diagonal centres acts largely as
/// integral action; this tells learning and integration apart.
#[derive(Debug, Clone)]
pub struct SmcIntegral {
    reference: ServoReference,
    kv: f64,
    gamma: f64,
    ki: f64,
    integral: Vector2<f64>,
}

impl SmcIntegral {
    pub fn new(params: &ControllerParams) -> Self {
        Self {
            reference: reference_of(params),
            kv: params.kv,
            gamma: params.gamma,
            ki: params.baseline.ki,
            integral: Vector2::zeros(),
        }
    }
}

impl Controller for SmcIntegral {
    fn law(&self) -> &str {
        Law::SmcIntegral.name()
    }

    fn diagnostic_names(&self) -> Vec<String> {
        Law::SmcIntegral
            .diagnostic_names()
            .iter()
            .map(|n| n.to_string())
            .collect()
    }

    fn diagnostics(&self) -> Vec<f64> {
        vec![self.integral[0], self.integral[1]]
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let r = self.reference.step(&obs.q, &obs.qdot, &obs.m_d, obs.target, obs.dt);
        // (18) with −K_i ∫s dt where the network's Ŵᵀ Ψ stands.
        let integral_term = -(self.ki * self.integral);
        let tau = torque(
            obs.model,
            &obs.q,
            &obs.qdot,
            &r.qdot_r,
            &r.qddot_r,
            &integral_term,
            &r.s,
            self.kv,
            self.gamma,
        );
        self.integral += r.s * obs.dt;
        Command::torque(tau).with_servo(r)
    }
}

/// `computed_torque`: the servo law's q̇_r, q̈_r tracked by τ = M̂ (q̈_r −
/// K_d s) + Ĉ q̇ + Ĝ, s = q̇ − q̇_r — the classical model-based baseline,
/// with no adaptation and no robust term.
#[derive(Debug, Clone)]
pub struct ComputedTorque {
    reference: ServoReference,
    kd: f64,
}

impl ComputedTorque {
    pub fn new(params: &ControllerParams) -> Self {
        Self {
            reference: reference_of(params),
            kd: params.baseline.kd,
        }
    }
}

impl Controller for ComputedTorque {
    fn law(&self) -> &str {
        Law::ComputedTorque.name()
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let r = self.reference.step(&obs.q, &obs.qdot, &obs.m_d, obs.target, obs.dt);
        let m = obs.model;
        let tau = m.mass_matrix(&obs.q) * (r.qddot_r - self.kd * r.s)
            + m.coriolis(&obs.q, &obs.qdot) * obs.qdot
            + m.gravity(&obs.q);
        Command::torque(tau).with_servo(r)
    }
}

/// `pd_gravity`: image-based PD with gravity compensation (Kelly's form),
/// τ = J_iᵀ K_p e − K_d q̇ + Ĝ(q), e = m_d − m; no feed-forward of V_o.
/// With no target it holds the joint position it had when the target was
/// lost, τ = K_d λ (q_hold − q) − K_d q̇ + Ĝ.
#[derive(Debug, Clone)]
pub struct PdGravity {
    kp: f64,
    kd: f64,
    lambda: f64,
    hold: Option<Vector2<f64>>,
}

impl PdGravity {
    pub fn new(params: &ControllerParams) -> Self {
        Self {
            kp: params.baseline.kp,
            kd: params.baseline.pd_kd,
            lambda: params.lambda,
            hold: None,
        }
    }
}

impl Controller for PdGravity {
    fn law(&self) -> &str {
        Law::PdGravity.name()
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let g = obs.model.gravity(&obs.q);
        let tau = match obs.target {
            Some(t) => {
                self.hold = None;
                let e = obs.m_d - t.m;
                t.robot_jacobian.transpose() * (self.kp * e) - self.kd * obs.qdot + g
            }
            None => {
                let hold = *self.hold.get_or_insert(obs.q);
                self.kd * self.lambda * (hold - obs.q) - self.kd * obs.qdot + g
            }
        };
        Command::torque(tau)
    }
}

/// `kinematic`: q̇ = q̇_r imposed exactly — velocity-controlled joints with
/// no dynamics, the ViSP / Corke IBVS setting and the best case of
/// perfect joint control.
#[derive(Debug, Clone)]
pub struct Kinematic {
    reference: ServoReference,
}

impl Kinematic {
    pub fn new(params: &ControllerParams) -> Self {
        Self {
            reference: reference_of(params),
        }
    }
}

impl Controller for Kinematic {
    fn law(&self) -> &str {
        Law::Kinematic.name()
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let r = self.reference.step(&obs.q, &obs.qdot, &obs.m_d, obs.target, obs.dt);
        Command::joint_velocity(r.qdot_r).with_servo(r)
    }
}
