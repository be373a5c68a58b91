//! The distributed containment controller of section 4: sliding surface
//! (11), reference velocity (12), RBF compensation (15)–(17) and the
//! torque (18) with the L2 robust term −s/(2γ²).

use nalgebra::{DVector, Matrix3, Matrix3x2, Vector2, Vector3};

use super::dynamics::NominalDynamics;
use super::rbf::{RbfNetwork, RbfParams};
use super::stereo::{Damping, damped_pseudo_inverse};

/// What the RBF network takes as input l_i (section 4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RbfInput {
    /// q − q(0), rad.
    JointOffset,
    /// q̇, rad/s.
    JointVelocity,
    /// q̇_r, rad/s.
    ReferenceVelocity,
    /// q̈_r, rad/s².
    ReferenceAcceleration,
}

/// Gains and options of one follower's controller. `Default` gives the
/// `paper` scenario's values (docs/design.md §3).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerParams {
    /// Λ = λ I in (11)–(12), 1/s. Default 1.0.
    pub lambda: f64,
    /// K_v in (18), N·m·s/rad. Default 50.
    pub kv: f64,
    /// γ of the L2 term −s/(2γ²) in (18). Default 0.2.
    pub gamma: f64,
    /// Network shape and adaptation gain η.
    pub rbf: RbfParams,
    /// Inputs l_i of the network, concatenated in this order.
    /// Default (q − q(0), q̇).
    pub rbf_inputs: Vec<RbfInput>,
    /// Whether Ŵᵀ Ψ is applied and adapted (off for ablations). Default on.
    pub use_rbf: bool,
    /// Damping of J⁺ near singular configurations. Default threshold and
    /// λ_max 20 px/rad: with the paper's rig, s_min(J_i) at m_d is about
    /// 100–155 px/rad for |q2| in 90°–150° and falls below 20 px/rad only
    /// for |q2| < 10° (the stretched arm, where depth cannot be changed).
    pub damping: Damping,
    /// Time constant of the first-order filter on the backward difference
    /// that estimates q̈_r, s; 0 takes the raw backward difference. The
    /// target features change once a camera frame, so the raw difference
    /// turns each frame into an impulse M Δq̇_r / dt, which doubles when dt
    /// halves; filtered at one camera period the torque is what an
    /// actuator could give (`paper` at 1 px jitter: τ1's std over the last
    /// 10 s 13.2–16.8 N·m raw at dt = 1 ms and 26.0–33.1 at 0.5 ms,
    /// 1.8–2.2 N·m filtered at both). Default 0.01, the `paper` camera's
    /// period (a scenario's default is its own camera's period).
    pub accel_filter_s: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            lambda: 1.0,
            kv: 50.0,
            gamma: 0.2,
            rbf: RbfParams::default(),
            rbf_inputs: vec![RbfInput::JointOffset, RbfInput::JointVelocity],
            use_rbf: true,
            damping: Damping {
                threshold: 20.0,
                max: 20.0,
            },
            accel_filter_s: 0.01,
        }
    }
}

/// What the servo law needs about the target point at this control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetFeedback {
    /// m_i: features of the target point (7), px.
    pub m: Vector3<f64>,
    /// J_i(q, m) of (10), px/rad.
    pub robot_jacobian: Matrix3x2<f64>,
    /// J_o(m) of (5), px/m.
    pub object_jacobian: Matrix3<f64>,
    /// V_o: the target point's velocity in the left camera frame, m/s.
    pub target_velocity: Vector3<f64>,
}

/// Everything the controller computed at one step (for logs and checks).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlTerms {
    /// τ of (18), N·m.
    pub tau: Vector2<f64>,
    /// s of (11).
    pub s: Vector2<f64>,
    /// e = m_d − m, px (zero while no target is known).
    pub e: Vector3<f64>,
    /// q̇_r of (12).
    pub qdot_r: Vector2<f64>,
    /// The estimate of q̈_r used in (18).
    pub qddot_r: Vector2<f64>,
    /// Ŵᵀ Ψ (zero with the RBF term off).
    pub rbf_output: Vector2<f64>,
    /// Whether J⁺ was damped.
    pub damped: bool,
    /// Smallest singular value of J_i, px/rad (NaN while no target).
    pub s_min: f64,
    /// Whether the projection onto ‖Ŵ‖ ≤ W_max acted in this step's
    /// adaptation.
    pub weights_bounded: bool,
}

/// (11): s = q̇ + J⁺ J_o V_o − J⁺ Λ e, i.e. s = q̇ − q̇_r.
pub fn sliding_surface(qdot: &Vector2<f64>, qdot_r: &Vector2<f64>) -> Vector2<f64> {
    qdot - qdot_r
}

/// (12): q̇_r = −J⁺ J_o V_o + J⁺ Λ e, with Λ = λ I.
pub fn reference_velocity(
    pinv: &nalgebra::Matrix2x3<f64>,
    object_jacobian: &Matrix3<f64>,
    target_velocity: &Vector3<f64>,
    lambda: f64,
    e: &Vector3<f64>,
) -> Vector2<f64> {
    pinv * (lambda * e - object_jacobian * target_velocity)
}

/// (18): τ = M q̈_r + C q̇_r + G + Ŵᵀ Ψ − s/(2γ²) − K_v s, with the
/// nominal M, C, G.
#[allow(clippy::too_many_arguments)]
pub fn torque(
    model: &NominalDynamics,
    q: &Vector2<f64>,
    qdot: &Vector2<f64>,
    qdot_r: &Vector2<f64>,
    qddot_r: &Vector2<f64>,
    rbf_output: &Vector2<f64>,
    s: &Vector2<f64>,
    kv: f64,
    gamma: f64,
) -> Vector2<f64> {
    model.mass_matrix(q) * qddot_r + model.coriolis(q, qdot) * qdot_r + model.gravity(q) + rbf_output
        - (0.5 / (gamma * gamma) + kv) * s
}

/// One follower's controller and its internal state (Ŵ, the q̈_r filter).
#[derive(Debug, Clone)]
pub struct FollowerController {
    params: ControllerParams,
    q0: Vector2<f64>,
    network: RbfNetwork,
    prev_qdot_r: Option<Vector2<f64>>,
    qddot_r: Vector2<f64>,
    /// Joint position held while no target is known (set when it is lost).
    hold: Option<Vector2<f64>>,
}

impl FollowerController {
    pub fn new(params: ControllerParams, q0: Vector2<f64>) -> Self {
        let network = RbfNetwork::new(params.rbf.clone());
        Self {
            params,
            q0,
            network,
            prev_qdot_r: None,
            qddot_r: Vector2::zeros(),
            hold: None,
        }
    }

    pub fn network(&self) -> &RbfNetwork {
        &self.network
    }

    /// One control period: computes τ from the target feedback and adapts
    /// Ŵ by (17). With no target known the follower holds the joint
    /// position it had when the target was lost, q̇_r = Λ (q_hold − q):
    /// the same law with the error taken in joint space, so gravity and
    /// model errors (which the RBF keeps learning) cannot make it creep;
    /// q̇_r = 0 would leave a velocity damper, which drifts at
    /// ‖G − Ĝ‖/(K_v + 1/(2γ²)) rad/s until the network has learnt G − Ĝ.
    pub fn step(
        &mut self,
        model: &NominalDynamics,
        q: &Vector2<f64>,
        qdot: &Vector2<f64>,
        m_d: &Vector3<f64>,
        target: Option<&TargetFeedback>,
        dt: f64,
    ) -> ControlTerms {
        let p = &self.params;
        let (qdot_r, e, damped, s_min) = match target {
            Some(t) => {
                let e = m_d - t.m;
                let pinv = damped_pseudo_inverse(&t.robot_jacobian, &p.damping);
                let qdot_r = reference_velocity(&pinv.pinv, &t.object_jacobian, &t.target_velocity, p.lambda, &e);
                (qdot_r, e, pinv.damped(), pinv.s_min)
            }
            None => {
                let hold = *self.hold.get_or_insert(*q);
                (p.lambda * (hold - q), Vector3::zeros(), false, f64::NAN)
            }
        };
        if target.is_some() {
            self.hold = None;
        }
        let qddot_r = self.reference_acceleration(&qdot_r, dt);
        let s = sliding_surface(qdot, &qdot_r);

        let p = &self.params;
        let (rbf_output, psi) = if p.use_rbf {
            let psi = self.network.basis(&self.rbf_input(q, qdot, &qdot_r, &qddot_r));
            (self.network.output(&psi), Some(psi))
        } else {
            (Vector2::zeros(), None)
        };
        let tau = torque(model, q, qdot, &qdot_r, &qddot_r, &rbf_output, &s, p.kv, p.gamma);
        let weights_bounded = psi.is_some_and(|psi| self.network.adapt(&psi, &s, dt));
        ControlTerms {
            tau,
            s,
            e,
            qdot_r,
            qddot_r,
            rbf_output,
            damped,
            s_min,
            weights_bounded,
        }
    }

    /// q̈_r from the backward difference of q̇_r, optionally low-passed:
    /// z ← z + (Δq̇_r/dt − z) dt/(τ_f + dt). Zero on the first step.
    fn reference_acceleration(&mut self, qdot_r: &Vector2<f64>, dt: f64) -> Vector2<f64> {
        if let Some(prev) = self.prev_qdot_r {
            let raw = (qdot_r - prev) / dt;
            let alpha = dt / (self.params.accel_filter_s + dt);
            self.qddot_r += alpha * (raw - self.qddot_r);
        }
        self.prev_qdot_r = Some(*qdot_r);
        self.qddot_r
    }

    fn rbf_input(
        &self,
        q: &Vector2<f64>,
        qdot: &Vector2<f64>,
        qdot_r: &Vector2<f64>,
        qddot_r: &Vector2<f64>,
    ) -> DVector<f64> {
        let parts: Vec<f64> = self
            .params
            .rbf_inputs
            .iter()
            .flat_map(|input| {
                let v = match input {
                    RbfInput::JointOffset => q - self.q0,
                    RbfInput::JointVelocity => *qdot,
                    RbfInput::ReferenceVelocity => *qdot_r,
                    RbfInput::ReferenceAcceleration => *qddot_r,
                };
                [v[0], v[1]]
            })
            .collect();
        DVector::from_vec(parts)
    }
}
