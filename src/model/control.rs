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

/// The true model error ω of Theorem 1 at a step, for a given q̇_r, q̈_r:
/// (M − M̂) q̈_r + (C − Ĉ) q̇_r + (G − Ĝ) + d + τ_d. Only the `oracle` law is
/// given it.
pub type ModelError<'a> = &'a dyn Fn(&Vector2<f64>, &Vector2<f64>) -> Vector2<f64>;

/// The control laws a follower can run (`[controller] law`, or per
/// follower `[[follower]] law`); docs/guide.md, *Control laws*, gives each one's equations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// (11)–(18): sliding surface, RBF compensation, L2 robust term.
    Paper,
    /// The same surface with K_i ∫s dt in place of the network.
    SmcIntegral,
    /// τ = M̂ (q̈_r − K_d s) + Ĉ q̇ + Ĝ: model-based tracking of q̇_r.
    ComputedTorque,
    /// τ = J_iᵀ K_p e − K_d q̇ + Ĝ(q): image-based PD with gravity
    /// compensation, no feed-forward of V_o.
    PdGravity,
    /// q̇ = q̇_r imposed exactly: velocity-controlled joints.
    Kinematic,
    /// (18) with the true ω in place of Ŵᵀ Ψ.
    Oracle,
}

impl Law {
    pub const ALL: [Law; 6] = [
        Law::Paper,
        Law::SmcIntegral,
        Law::ComputedTorque,
        Law::PdGravity,
        Law::Kinematic,
        Law::Oracle,
    ];

    /// The name scenario files use.
    pub fn name(self) -> &'static str {
        match self {
            Law::Paper => "paper",
            Law::SmcIntegral => "smc_integral",
            Law::ComputedTorque => "computed_torque",
            Law::PdGravity => "pd_gravity",
            Law::Kinematic => "kinematic",
            Law::Oracle => "oracle",
        }
    }

    /// The extra values the law logs at every step (columns `F_<name>` of
    /// timeseries.csv), in order.
    pub fn diagnostic_names(self) -> &'static [&'static str] {
        match self {
            Law::SmcIntegral => &["integral_s1", "integral_s2"],
            _ => &[],
        }
    }

    /// The gains a tuning of this law searches (`python -m stereoservo
    /// tune`, issue 30), each log-uniformly over its range: every gain the
    /// law's torque depends on, and no other (`pd_gravity`'s λ acts only
    /// while it sees nothing; `oracle` has no network to adapt). The
    /// ranges reach at least a decade either side of the defaults
    /// ([`BaselineGains`], [`ControllerParams`]) where the law stays
    /// defined, so a tuning can leave the default behind (K_i reaches
    /// 10⁵: on `paper` at 1 px a search over [10, 10⁴] ended at 9758, its
    /// edge); what chatters
    /// (`computed_torque` above K_d ≈ 1.1/dt) is the study's
    /// torque-variation limit to refuse, not the range's.
    pub fn search_space(self) -> &'static [GainRange] {
        const LAMBDA: GainRange = GainRange::new("controller.lambda", 0.1, 10.0, |p| p.lambda);
        const KV: GainRange = GainRange::new("controller.kv", 1.0, 1000.0, |p| p.kv);
        const GAMMA: GainRange = GainRange::new("controller.gamma", 0.02, 2.0, |p| p.gamma);
        const ETA: GainRange = GainRange::new("controller.eta", 1.0, 10_000.0, |p| p.rbf.eta);
        const KI: GainRange = GainRange::new("controller.smc_ki", 10.0, 100_000.0, |p| p.baseline.ki);
        const CT_KD: GainRange = GainRange::new("controller.ct_kd", 10.0, 3000.0, |p| p.baseline.kd);
        const PD_KP: GainRange = GainRange::new("controller.pd_kp", 1e-4, 1.0, |p| p.baseline.kp);
        const PD_KD: GainRange = GainRange::new("controller.pd_kd", 1.0, 1000.0, |p| p.baseline.pd_kd);
        match self {
            Law::Paper => &[LAMBDA, KV, GAMMA, ETA],
            Law::Oracle => &[LAMBDA, KV, GAMMA],
            Law::SmcIntegral => &[LAMBDA, KV, GAMMA, KI],
            Law::ComputedTorque => &[LAMBDA, CT_KD],
            Law::PdGravity => &[PD_KP, PD_KD],
            Law::Kinematic => &[LAMBDA],
        }
    }
}

impl std::str::FromStr for Law {
    type Err = String;

    /// A law by the name scenario files use.
    fn from_str(name: &str) -> Result<Self, String> {
        Law::ALL.into_iter().find(|l| l.name() == name).ok_or_else(|| {
            let names: Vec<_> = Law::ALL.iter().map(|l| l.name()).collect();
            format!("unknown law `{name}`: the laws are {}", names.join(", "))
        })
    }
}

/// One gain of a law's search space ([`Law::search_space`]): the `--set`
/// key that sets it, the range a tuning draws it from, log-uniformly (in
/// the key's own unit, docs/scenario.md), and where the gain lies in the
/// controller's parameters (the value a tuning starts from).
#[derive(Debug, Clone, Copy)]
pub struct GainRange {
    pub key: &'static str,
    pub low: f64,
    pub high: f64,
    pub value: fn(&ControllerParams) -> f64,
}

impl GainRange {
    const fn new(key: &'static str, low: f64, high: f64, value: fn(&ControllerParams) -> f64) -> Self {
        Self { key, low, high, value }
    }
}

/// Gains of the baseline laws. The defaults were tuned on `paper`
/// (analytic, 20 s; docs/results.md, *Control laws*).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselineGains {
    /// K_i of `smc_integral`, N·m/rad. Default 500: of 50, 200, 500, 1000,
    /// 3000 (14.1 / 1.99 / 0.85 / 0.70 / 0.29 mm) the smallest that matches
    /// the paper law's accuracy (0.84 mm), so the two compare at equal
    /// accuracy.
    pub ki: f64,
    /// K_d of `computed_torque`, 1/s. Default 1000: the offset the 10 %
    /// model error leaves falls as 1/K_d (69 / 17 / 6.7 / 3.3 mm at 50 /
    /// 200 / 500 / 1000), but s decays by a factor 1 − K_d dt M̂/M per
    /// step, which alternates in sign above K_d ≈ 1.1/dt: 1500 and 2000
    /// chatter at dt = 1 ms (their torque variation falls 1.6× and 5.9×
    /// at dt = 0.5 ms, against none for 1000).
    pub kd: f64,
    /// K_p of `pd_gravity`, N·m·rad/px². Default 0.01.
    pub kp: f64,
    /// K_d of `pd_gravity`, N·m·s/rad. Default 100: with K_p = 0.01 the
    /// least torque (peak 1013 N·m, from the first frame's 117 px error)
    /// of the pairs K_p ∈ {0.003, 0.01, 0.03} × K_d ∈ {5, 20, 50, 100,
    /// 200} that end every follower in the hull (9.5 mm); smaller K_p
    /// leaves the gravity error's offset outside it, larger ones need
    /// more damping and torque.
    pub pd_kd: f64,
}

impl Default for BaselineGains {
    fn default() -> Self {
        Self {
            ki: 500.0,
            kd: 1000.0,
            kp: 0.01,
            pd_kd: 100.0,
        }
    }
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
    /// Gains of the laws other than the paper's.
    pub baseline: BaselineGains,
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
            baseline: BaselineGains::default(),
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
    /// q̇_r (12), q̈_r, s (11), e and the damping of J⁺.
    pub reference: Reference,
    /// Ŵᵀ Ψ (zero with the RBF term off).
    pub rbf_output: Vector2<f64>,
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

/// The servo law's reference (11)–(12) and its state: q̇_r from the
/// target feedback (or, with no target, from the joint position held since
/// it was lost), q̈_r from its filtered backward difference, and s. Every
/// law built on the sliding surface shares it.
#[derive(Debug, Clone)]
pub struct ServoReference {
    lambda: f64,
    damping: Damping,
    accel_filter_s: f64,
    prev_qdot_r: Option<Vector2<f64>>,
    qddot_r: Vector2<f64>,
    /// Joint position held while no target is known (set when it is lost).
    hold: Option<Vector2<f64>>,
}

/// What [`ServoReference::step`] gives at one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// q̇_r of (12), rad/s.
    pub qdot_r: Vector2<f64>,
    /// The estimate of q̈_r, rad/s².
    pub qddot_r: Vector2<f64>,
    /// s = q̇ − q̇_r of (11).
    pub s: Vector2<f64>,
    /// e = m_d − m, px (zero while no target is known).
    pub e: Vector3<f64>,
    /// Whether J⁺ was damped.
    pub damped: bool,
    /// s_min(J_i), px/rad (NaN while no target).
    pub s_min: f64,
}

impl Reference {
    /// No reference at all (a law not built on the sliding surface): zero
    /// rates, s = 0, nothing damped.
    pub fn none() -> Self {
        Self {
            qdot_r: Vector2::zeros(),
            qddot_r: Vector2::zeros(),
            s: Vector2::zeros(),
            e: Vector3::zeros(),
            damped: false,
            s_min: f64::NAN,
        }
    }
}

impl ServoReference {
    /// Λ = λ I, the damping of J⁺ and the q̈_r filter's time constant.
    pub fn new(lambda: f64, damping: Damping, accel_filter_s: f64) -> Self {
        Self {
            lambda,
            damping,
            accel_filter_s,
            prev_qdot_r: None,
            qddot_r: Vector2::zeros(),
            hold: None,
        }
    }

    /// One control period. With no target known the follower holds the
    /// joint position it had when the target was lost, q̇_r = Λ (q_hold −
    /// q): the same law with the error taken in joint space, so gravity
    /// and model errors cannot make it creep; q̇_r = 0 would leave a
    /// velocity damper, which drifts at ‖G − Ĝ‖/(K_v + 1/(2γ²)) rad/s
    /// until the network has learnt G − Ĝ.
    pub fn step(
        &mut self,
        q: &Vector2<f64>,
        qdot: &Vector2<f64>,
        m_d: &Vector3<f64>,
        target: Option<&TargetFeedback>,
        dt: f64,
    ) -> Reference {
        let (qdot_r, e, damped, s_min) = match target {
            Some(t) => {
                let e = m_d - t.m;
                let pinv = damped_pseudo_inverse(&t.robot_jacobian, &self.damping);
                let qdot_r = reference_velocity(&pinv.pinv, &t.object_jacobian, &t.target_velocity, self.lambda, &e);
                (qdot_r, e, pinv.damped(), pinv.s_min)
            }
            None => {
                let hold = *self.hold.get_or_insert(*q);
                (self.lambda * (hold - q), Vector3::zeros(), false, f64::NAN)
            }
        };
        if target.is_some() {
            self.hold = None;
        }
        let qddot_r = self.reference_acceleration(&qdot_r, dt);
        Reference {
            qdot_r,
            qddot_r,
            s: sliding_surface(qdot, &qdot_r),
            e,
            damped,
            s_min,
        }
    }

    /// q̈_r from the backward difference of q̇_r, optionally low-passed:
    /// z ← z + (Δq̇_r/dt − z) dt/(τ_f + dt). Zero on the first step.
    fn reference_acceleration(&mut self, qdot_r: &Vector2<f64>, dt: f64) -> Vector2<f64> {
        if let Some(prev) = self.prev_qdot_r {
            let raw = (qdot_r - prev) / dt;
            let alpha = dt / (self.accel_filter_s + dt);
            self.qddot_r += alpha * (raw - self.qddot_r);
        }
        self.prev_qdot_r = Some(*qdot_r);
        self.qddot_r
    }
}

/// One follower's controller of section 4 and its internal state (the
/// servo reference, Ŵ).
#[derive(Debug, Clone)]
pub struct FollowerController {
    params: ControllerParams,
    q0: Vector2<f64>,
    reference: ServoReference,
    network: RbfNetwork,
}

impl FollowerController {
    pub fn new(params: ControllerParams, q0: Vector2<f64>) -> Self {
        let network = RbfNetwork::new(params.rbf.clone());
        let reference = ServoReference::new(params.lambda, params.damping, params.accel_filter_s);
        Self {
            params,
            q0,
            reference,
            network,
        }
    }

    pub fn network(&self) -> &RbfNetwork {
        &self.network
    }

    /// One control period: computes τ (18) from the target feedback
    /// ([`ServoReference::step`]) and adapts Ŵ by (17). `model_error`, if
    /// given, is the true ω for the step's q̇_r, q̈_r: it takes the place
    /// of Ŵᵀ Ψ (the `oracle` law of (14)) and the network is not adapted.
    pub fn step(
        &mut self,
        model: &NominalDynamics,
        q: &Vector2<f64>,
        qdot: &Vector2<f64>,
        m_d: &Vector3<f64>,
        target: Option<&TargetFeedback>,
        dt: f64,
    ) -> ControlTerms {
        self.step_with(model, q, qdot, m_d, target, dt, None)
    }

    /// [`FollowerController::step`] with the oracle's ω.
    #[allow(clippy::too_many_arguments)]
    pub fn step_with(
        &mut self,
        model: &NominalDynamics,
        q: &Vector2<f64>,
        qdot: &Vector2<f64>,
        m_d: &Vector3<f64>,
        target: Option<&TargetFeedback>,
        dt: f64,
        model_error: Option<ModelError>,
    ) -> ControlTerms {
        let r = self.reference.step(q, qdot, m_d, target, dt);
        let (qdot_r, qddot_r, s) = (r.qdot_r, r.qddot_r, r.s);
        let p = &self.params;
        // Ŵᵀ Ψ enters τ with the weights as they are; (17) then adapts them
        // with this step's s, which τ does not change.
        let (rbf_output, weights_bounded) = match model_error {
            Some(omega) => (omega(&qdot_r, &qddot_r), false),
            None if p.use_rbf => {
                let psi = self.network.basis(&self.rbf_input(q, qdot, &qdot_r, &qddot_r));
                self.network.output_and_adapt(&psi, &s, dt)
            }
            None => (Vector2::zeros(), false),
        };
        let tau = torque(model, q, qdot, &qdot_r, &qddot_r, &rbf_output, &s, p.kv, p.gamma);
        ControlTerms {
            tau,
            reference: r,
            rbf_output,
            weights_bounded,
        }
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
