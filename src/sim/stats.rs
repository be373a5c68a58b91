//! One follower's statistics over a run, per control step: the measured
//! image error, hull membership, the damping and weight-bound counts, the effort, peak
//! and variation of the torque, and the two sides of Theorem 1's L2-gain
//! inequality with the Lyapunov balance behind it.

use nalgebra::Vector2;

use super::report::L2GainCheck;

/// What one control step contributes to the statistics.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepRecord {
    /// ‖e‖ of this step, px, when the follower has a target point.
    pub image_error: Option<f64>,
    /// Whether the step is in the second half of the run.
    pub last_half: bool,
    pub damped: bool,
    /// Whether the tip is inside the leaders' hull.
    pub inside_hull: bool,
    /// The sliding surface s, the true s M(q) s and ω of Theorem 1.
    pub s: Vector2<f64>,
    pub s_m_s: f64,
    pub omega: Vector2<f64>,
    /// ‖Ŵ‖² after this step's adaptation.
    pub weight_norm2: f64,
    /// The torque applied over this step, N·m.
    pub tau: Vector2<f64>,
}

/// The gains the L2 and Lyapunov terms are weighed with.
#[derive(Debug, Clone, Copy)]
pub(super) struct Gains {
    pub kv: f64,
    pub gamma: f64,
    pub eta: f64,
    pub dt: f64,
}

/// Running statistics of one follower.
#[derive(Debug, Clone, Default)]
pub(super) struct FollowerStats {
    max_e: f64,
    sum_e2_last_half: f64,
    frames_last_half: usize,
    /// Control steps with the damped pseudo-inverse active.
    pub damped_steps: usize,
    /// Control steps at which the projection ‖Ŵ‖ ≤ W_max acted.
    pub bounded_steps: usize,
    /// Control steps at which the actuators' limits cut the torque.
    pub saturated_steps: usize,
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
    /// ∫ ‖τ‖² dt, max |τ_j|, Σ |Δτ_j|, and the last τ.
    effort: f64,
    peak_torque: f64,
    torque_variation: f64,
    last_tau: Option<Vector2<f64>>,
}

impl FollowerStats {
    /// Adds control step `step`.
    pub fn record(&mut self, step: usize, r: &StepRecord, g: &Gains) {
        if let Some(e) = r.image_error {
            self.max_e = self.max_e.max(e);
            if r.last_half {
                self.sum_e2_last_half += e * e;
                self.frames_last_half += 1;
            }
        }
        if r.damped {
            self.damped_steps += 1;
        }
        self.effort += r.tau.norm_squared() * g.dt;
        self.peak_torque = self.peak_torque.max(r.tau.abs().max());
        if let Some(last) = self.last_tau {
            self.torque_variation += (r.tau - last).abs().sum();
        }
        self.last_tau = Some(r.tau);
        self.inside_now = r.inside_hull;
        if !r.inside_hull {
            self.last_outside_step = Some(step);
        }
        let gamma2 = g.gamma * g.gamma;
        let s = &r.s;
        self.l2_lhs += 2.0 * g.kv * s.norm_squared() * g.dt;
        self.l2_omega += gamma2 * r.omega.norm_squared() * g.dt;
        self.l2_s0.get_or_insert(r.s_m_s);
        // Lyapunov balance of (20)–(22), trapezoidal in time.
        let w_term = if g.eta > 0.0 {
            self.w_norm2_before / (2.0 * g.eta)
        } else {
            0.0
        };
        self.v_last = 0.5 * r.s_m_s + w_term;
        self.v_first.get_or_insert(self.v_last);
        let v_dot = -(g.kv + 0.5 / gamma2) * s.norm_squared() - s.dot(&r.omega);
        if let Some(prev) = self.v_dot_last {
            self.v_dot_integral += 0.5 * (prev + v_dot) * g.dt;
        }
        self.v_dot_last = Some(v_dot);
        self.w_norm2_before = r.weight_norm2;
    }

    /// The time after which the tip stays inside the hull to the end
    /// (`None` if it is outside at the end).
    pub fn hull_entry_time_s(&self, dt: f64) -> Option<f64> {
        self.inside_now
            .then(|| self.last_outside_step.map_or(0.0, |k| (k + 1) as f64 * dt))
    }

    /// ∫ ‖τ‖² dt over the run, N²·m²·s.
    pub fn control_effort(&self) -> f64 {
        self.effort
    }

    /// The largest |τ_j| of any step, N·m.
    pub fn peak_torque_nm(&self) -> f64 {
        self.peak_torque
    }

    /// Σ over steps and joints of |τ_j(k) − τ_j(k − 1)|, N·m: how much the
    /// torque chatters.
    pub fn torque_variation_nm(&self) -> f64 {
        self.torque_variation
    }

    /// max ‖e‖ over the run, counting `final_e` (the last frame's) too.
    pub fn max_image_error_px(&self, final_e: f64) -> f64 {
        self.max_e.max(if final_e.is_finite() { final_e } else { 0.0 })
    }

    /// RMS of ‖e‖ over the second half of the run (NaN without a frame).
    pub fn rms_image_error_last_half_px(&self) -> f64 {
        if self.frames_last_half > 0 {
            (self.sum_e2_last_half / self.frames_last_half as f64).sqrt()
        } else {
            f64::NAN
        }
    }

    /// Theorem 1's check of a run that departs from the theorem's loop in
    /// `departures` (none: the ideal case).
    pub fn l2_gain(&self, departures: Vec<&'static str>) -> L2GainCheck {
        L2GainCheck::new(
            self.l2_lhs,
            self.l2_omega + self.l2_s0.unwrap_or(0.0),
            self.v_last - self.v_first.unwrap_or(0.0),
            self.v_dot_integral,
            departures,
        )
    }
}

/// How a run of `sc` measured by `measure` differs from the loop Theorem 1
/// assumes (empty: it is that loop up to its time step). Followers that
/// lost a neighbour or saturated add their own at the end of the run.
pub(super) fn theorem_1_departures(sc: &crate::scenario::Scenario, measure: &str) -> Vec<&'static str> {
    use crate::scenario::VelocitySource;
    let noise = sc.noise();
    let c = sc.controller();
    [
        (measure != "analytic", "measured through pixels (extraction errors)"),
        (
            (sc.camera_rate_hz() * sc.dt() - 1.0).abs() > 1e-9,
            "sampled measurements (a camera frame every few control steps: s jumps at frames)",
        ),
        (noise.centroid_sigma_px > 0.0, "centroid noise"),
        (noise.latency_frames > 0, "latency"),
        (noise.drop_prob > 0.0, "dropped frames"),
        (sc.velocity() != VelocitySource::Exact, "V_o estimated, not exact"),
        (c.accel_filter_s > 0.0, "qddot_r filtered (accel_filter_s > 0)"),
        (
            sc.plant().torque_limit.is_some() || sc.plant().torque_rate_limit.is_some(),
            "actuator limits",
        ),
    ]
    .into_iter()
    .filter_map(|(departs, what)| departs.then_some(what))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: Gains = Gains {
        kv: 50.0,
        gamma: 0.2,
        eta: 200.0,
        dt: 0.001,
    };

    fn step(e: Option<f64>, last_half: bool, inside: bool) -> StepRecord {
        StepRecord {
            image_error: e,
            last_half,
            damped: false,
            inside_hull: inside,
            s: Vector2::zeros(),
            s_m_s: 0.0,
            omega: Vector2::zeros(),
            weight_norm2: 0.0,
            tau: Vector2::zeros(),
        }
    }

    #[test]
    fn the_hull_entry_is_the_step_after_the_last_one_outside() {
        let mut st = FollowerStats::default();
        for k in 0..10 {
            st.record(k, &step(None, false, k >= 4 && k != 6), &G);
        }
        assert_eq!(st.hull_entry_time_s(G.dt), Some(7.0 * G.dt));
        st.record(10, &step(None, false, false), &G);
        assert_eq!(st.hull_entry_time_s(G.dt), None);
        let mut always = FollowerStats::default();
        always.record(0, &step(None, false, true), &G);
        assert_eq!(always.hull_entry_time_s(G.dt), Some(0.0));
    }

    #[test]
    fn image_errors_count_only_with_a_target_and_rms_only_in_the_last_half() {
        let mut st = FollowerStats::default();
        st.record(0, &step(Some(9.0), false, true), &G);
        st.record(1, &step(None, true, true), &G);
        st.record(2, &step(Some(3.0), true, true), &G);
        st.record(3, &step(Some(4.0), true, true), &G);
        assert_eq!(st.max_image_error_px(f64::NAN), 9.0);
        assert_eq!(st.max_image_error_px(12.0), 12.0);
        assert!((st.rms_image_error_last_half_px() - 12.5f64.sqrt()).abs() < 1e-12);
        assert!(FollowerStats::default().rms_image_error_last_half_px().is_nan());
    }

    #[test]
    fn the_l2_sides_integrate_2kv_s_squared_and_gamma_squared_omega_squared() {
        let mut st = FollowerStats::default();
        let mut r = step(None, false, true);
        r.s = Vector2::new(0.1, -0.2);
        r.omega = Vector2::new(1.0, 2.0);
        r.s_m_s = 0.3;
        for k in 0..1000 {
            st.record(k, &r, &G);
        }
        let l2 = st.l2_gain(Vec::new());
        assert!((l2.lhs - 2.0 * 50.0 * 0.05 * 1.0).abs() < 1e-9, "{}", l2.lhs);
        assert!((l2.rhs - (0.04 * 5.0 * 1.0 + 0.3)).abs() < 1e-9, "{}", l2.rhs);
        // A constant s and ω: V̇ is constant, integrated over 999 steps.
        let v_dot = -(50.0 + 0.5 / 0.04) * 0.05 - (0.1 - 0.4);
        assert!((l2.lyapunov_rate_integral - v_dot * 0.999).abs() < 1e-9);
    }

    #[test]
    fn effort_peak_and_variation_of_the_torque() {
        let mut st = FollowerStats::default();
        for (k, tau) in [[1.0, -2.0], [3.0, -2.0], [-1.0, 0.0]].into_iter().enumerate() {
            let mut r = step(Some(0.0), false, true);
            r.tau = Vector2::from(tau);
            st.record(k, &r, &G);
        }
        assert!((st.control_effort() - (5.0 + 13.0 + 1.0) * G.dt).abs() < 1e-15);
        assert_eq!(st.peak_torque_nm(), 3.0);
        assert_eq!(st.torque_variation_nm(), 2.0 + 4.0 + 2.0);
    }
}
