//! Euler–Lagrange dynamics (1) of the 2-DOF followers.
//!
//! [`NominalDynamics`] is the model the controller knows (paper, section 5).
//! [`Plant`] is the "true" arm that is integrated: scaled inertia, Coriolis
//! and gravity, friction and an external disturbance τ_d(t). The difference
//! between the two is the unknown ω_i of (13) that the RBF network learns.

use nalgebra::{Matrix2, Vector2};

/// The paper's nominal M, C, G (section 5), with h = 0.21 sin q2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalDynamics;

impl NominalDynamics {
    /// Inertia matrix M(q), kg·m².
    pub fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let c2 = q[1].cos();
        let m12 = 0.52 + 0.21 * c2;
        Matrix2::new(2.91 + 0.42 * c2, m12, m12, 0.52)
    }

    /// Time derivative Ṁ(q, q̇) (used to test that Ṁ − 2C is skew-symmetric).
    pub fn mass_matrix_dot(&self, q: &Vector2<f64>, qdot: &Vector2<f64>) -> Matrix2<f64> {
        let s2 = q[1].sin() * qdot[1];
        Matrix2::new(-0.42 * s2, -0.21 * s2, -0.21 * s2, 0.0)
    }

    /// Coriolis and centrifugal matrix C(q, q̇), with h = 0.21 sin q2:
    /// C = [[−h q̇2, −h (q̇1 + q̇2)], [h q̇1, 0]].
    pub fn coriolis(&self, q: &Vector2<f64>, qdot: &Vector2<f64>) -> Matrix2<f64> {
        let h = 0.21 * q[1].sin();
        Matrix2::new(-h * qdot[1], -h * (qdot[0] + qdot[1]), h * qdot[0], 0.0)
    }

    /// Gravity torques G(q) = (41.88 sin q1 + 4.58 sin q12, 4.58 sin q12), N·m.
    pub fn gravity(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let g12 = 4.58 * (q[0] + q[1]).sin();
        Vector2::new(41.88 * q[0].sin() + g12, g12)
    }
}

/// Parameters of the true plant (docs/design.md §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams {
    /// Factor applied to the nominal M, C and G. Default 1.10.
    pub inertia_scale: f64,
    /// Viscous friction coefficient, N·m·s/rad. Default 0.5.
    pub viscous: f64,
    /// Coulomb friction magnitude, N·m. Default 0.
    pub coulomb: f64,
    /// Joint speed over which Coulomb friction ramps up (tanh), rad/s:
    /// a regularisation that keeps RK4 well-behaved. Default 0.01.
    pub coulomb_smoothing: f64,
    /// Amplitudes of τ_d = (a1 sin ω1 t, a2 cos ω2 t), N·m. Default (0.5, 0.5).
    pub disturbance_amplitude: Vector2<f64>,
    /// Angular frequencies of τ_d, rad/s. Default (2, 2).
    pub disturbance_omega: Vector2<f64>,
    /// The actuators' saturation: |τ_j| ≤ this, N·m. Default none.
    pub torque_limit: Option<f64>,
    /// The actuators' slew rate: |τ̇_j| ≤ this, N·m/s. Default none.
    pub torque_rate_limit: Option<f64>,
    /// What the joints' encoders tell the controller. Default exact.
    pub encoders: super::encoder::EncoderParams,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            inertia_scale: 1.10,
            viscous: 0.5,
            coulomb: 0.0,
            coulomb_smoothing: 0.01,
            disturbance_amplitude: Vector2::new(0.5, 0.5),
            disturbance_omega: Vector2::new(2.0, 2.0),
            torque_limit: None,
            torque_rate_limit: None,
            encoders: super::encoder::EncoderParams::default(),
        }
    }
}

impl PlantParams {
    /// An exact model: no scaling, friction or disturbance (ω ≡ 0).
    pub fn exact() -> Self {
        Self {
            inertia_scale: 1.0,
            viscous: 0.0,
            coulomb: 0.0,
            disturbance_amplitude: Vector2::zeros(),
            ..Self::default()
        }
    }
}

/// The true arm: (1) with M, C, G scaled, friction d_i and disturbance τ_di.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    pub params: PlantParams,
}

impl Plant {
    pub fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        self.params.inertia_scale * NominalDynamics.mass_matrix(q)
    }

    pub fn coriolis(&self, q: &Vector2<f64>, qdot: &Vector2<f64>) -> Matrix2<f64> {
        self.params.inertia_scale * NominalDynamics.coriolis(q, qdot)
    }

    pub fn gravity(&self, q: &Vector2<f64>) -> Vector2<f64> {
        self.params.inertia_scale * NominalDynamics.gravity(q)
    }

    /// Joint friction d_i(q̇): viscous plus (smoothed) Coulomb.
    pub fn friction(&self, qdot: &Vector2<f64>) -> Vector2<f64> {
        let p = &self.params;
        qdot.map(|w| p.viscous * w + p.coulomb * (w / p.coulomb_smoothing).tanh())
    }

    /// External disturbance τ_d(t) = (a1 sin ω1 t, a2 cos ω2 t).
    pub fn disturbance(&self, t: f64) -> Vector2<f64> {
        let p = &self.params;
        Vector2::new(
            p.disturbance_amplitude[0] * (p.disturbance_omega[0] * t).sin(),
            p.disturbance_amplitude[1] * (p.disturbance_omega[1] * t).cos(),
        )
    }

    /// Forward dynamics of (1): q̈ = M⁻¹ (τ − C q̇ − G − d − τ_d).
    pub fn acceleration(&self, t: f64, q: &Vector2<f64>, qdot: &Vector2<f64>, tau: &Vector2<f64>) -> Vector2<f64> {
        let rhs = tau - self.coriolis(q, qdot) * qdot - self.gravity(q) - self.friction(qdot) - self.disturbance(t);
        solve_spd2(&self.mass_matrix(q), &rhs)
    }

    /// One classical RK4 step of length `dt` with τ held (zero-order hold
    /// over the control period).
    pub fn rk4_step(
        &self,
        t: f64,
        dt: f64,
        q: &Vector2<f64>,
        qdot: &Vector2<f64>,
        tau: &Vector2<f64>,
    ) -> (Vector2<f64>, Vector2<f64>) {
        let f = |t: f64, q: &Vector2<f64>, w: &Vector2<f64>| (*w, self.acceleration(t, q, w, tau));
        let (k1q, k1w) = f(t, q, qdot);
        let (k2q, k2w) = f(t + 0.5 * dt, &(q + 0.5 * dt * k1q), &(qdot + 0.5 * dt * k1w));
        let (k3q, k3w) = f(t + 0.5 * dt, &(q + 0.5 * dt * k2q), &(qdot + 0.5 * dt * k2w));
        let (k4q, k4w) = f(t + dt, &(q + dt * k3q), &(qdot + dt * k3w));
        (
            q + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q),
            qdot + dt / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w),
        )
    }
}

/// What the actuators deliver of a commanded torque: each joint's torque
/// moved from `last` (the torque of the step before, if any) towards
/// `commanded` by at most `torque_rate_limit`·dt, then clipped to
/// ±`torque_limit`; and whether either limit acted.
pub fn actuate(
    params: &PlantParams,
    commanded: &Vector2<f64>,
    last: Option<&Vector2<f64>>,
    dt: f64,
) -> (Vector2<f64>, bool) {
    let mut tau = *commanded;
    if let (Some(rate), Some(last)) = (params.torque_rate_limit, last) {
        let step = rate * dt;
        tau = tau.zip_map(last, |c, l| c.clamp(l - step, l + step));
    }
    if let Some(limit) = params.torque_limit {
        tau = tau.map(|c| c.clamp(-limit, limit));
    }
    (tau, tau != *commanded)
}

/// Solves M x = b for a symmetric positive-definite 2×2 M (closed form).
fn solve_spd2(m: &Matrix2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    Vector2::new(
        (m[(1, 1)] * b[0] - m[(0, 1)] * b[1]) / det,
        (m[(0, 0)] * b[1] - m[(1, 0)] * b[0]) / det,
    )
}
