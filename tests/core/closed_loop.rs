//! The paper's closed loop with analytic (exact-projection) measurements.

use stereoservo::Scenario;
use stereoservo::sim::{self, Analytic, FollowerSample, RunReport};

use crate::common::paper_with;

fn run(scenario: &Scenario) -> (RunReport, Vec<(f64, Vec<FollowerSample>)>) {
    let mut series = Vec::new();
    let report = sim::run(scenario, &mut Analytic::new(scenario.seed()), &mut series).expect("run succeeds");
    (report, series)
}

#[test]
fn paper_followers_enter_the_hull_by_10_s_and_end_within_1_mm() {
    let (report, _) = run(&Scenario::paper());
    for f in &report.followers {
        println!(
            "{}: containment error {:.4} mm, hull entry {:?} s, final |e| {:.4} px",
            f.id,
            f.final_containment_error_m * 1e3,
            f.hull_entry_time_s,
            f.final_image_error_px
        );
        let entry = f
            .hull_entry_time_s
            .unwrap_or_else(|| panic!("{} ends outside the hull", f.id));
        assert!(entry <= 10.0, "{} enters the hull at {entry} s", f.id);
        assert!(
            f.final_containment_error_m <= 1e-3,
            "{}: {} m",
            f.id,
            f.final_containment_error_m
        );
        assert!(
            (f.final_sigma_px - 80.0).abs() < 1.0,
            "{}: σ = {}",
            f.id,
            f.final_sigma_px
        );
    }
}

#[test]
fn paper_keeps_every_graph_edge_in_view_for_the_whole_run() {
    let (report, _) = run(&Scenario::paper());
    assert_eq!(report.timing.camera_frames, 2001);
    for f in &report.followers {
        assert_eq!(f.lost_measurements, 0, "{} lost a neighbour", f.id);
    }
    // Nothing happens but each follower's set-point being taught when its
    // first second of frames (100, the last at t = 0.99 s) is in.
    assert_eq!(report.events.len(), report.followers.len(), "{:?}", report.events);
    assert!(
        report
            .events
            .iter()
            .all(|e| e.kind == sim::EventKind::SetPointTaught && (e.t - 0.99).abs() < 1e-9),
        "{:?}",
        report.events
    );
}

#[test]
fn static_leaders_with_an_exact_model_converge_to_within_0_05_mm() {
    // PlantParams::exact(): no scaling, friction or disturbance.
    let sc = paper_with(&[
        ("plant.inertia_scale", "1.0"),
        ("plant.viscous", "0.0"),
        ("plant.coulomb", "0.0"),
        ("plant.disturbance_amplitude", "[0.0, 0.0]"),
        ("leader.L1.amplitude", "[0.0, 0.0]"),
        ("leader.L2.amplitude", "[0.0, 0.0]"),
        ("leader.L3.amplitude", "[0.0, 0.0]"),
    ]);
    assert_eq!(*sc.plant(), stereoservo::model::dynamics::PlantParams::exact());
    let (report, _) = run(&sc);
    for f in &report.followers {
        println!("{}: {:.6} mm", f.id, f.final_containment_error_m * 1e3);
        assert!(
            f.final_containment_error_m <= 5e-5,
            "{}: {} m",
            f.id,
            f.final_containment_error_m
        );
    }
}

#[test]
fn rbf_term_reduces_the_image_error_under_model_error_and_disturbance() {
    let with = run(&Scenario::paper()).0;
    let without = run(&paper_with(&[("controller.rbf", "false")])).0;
    for (a, b) in with.followers.iter().zip(&without.followers) {
        println!(
            "{}: RMS |e| over the last 10 s {:.4} px with RBF, {:.4} px without; containment {:.4} vs {:.4} mm",
            a.id,
            a.rms_image_error_last_half_px,
            b.rms_image_error_last_half_px,
            a.final_containment_error_m * 1e3,
            b.final_containment_error_m * 1e3
        );
        assert!(
            a.rms_image_error_last_half_px < 0.5 * b.rms_image_error_last_half_px,
            "{}: {} vs {}",
            a.id,
            a.rms_image_error_last_half_px,
            b.rms_image_error_last_half_px
        );
    }
}

/// Theorem 1 with W* = 0 (so ε = ω): ∫ξ²‖s‖² ≤ γ²∫‖ω‖² + s(0)ᵀM s(0) for
/// ξ² = 2K_v, in the ideal case: exact measurement at every control step,
/// the exact target velocity V_o, and q̈_r the derivative of q̇_r, as (22)
/// takes it (the raw backward difference, `accel_filter_s = 0`, not the
/// default filter at the camera period).
///
/// The proof integrates V̇ of (22); the simulation is discrete (RK4 with τ
/// held over a step, q̈_r by backward difference, Euler adaptation), so
/// V(T) − V(0) = ∫V̇ dt + δ with a discretisation residual δ. The bound then
/// reads lhs ≤ rhs + 2|δ|: that is the tolerance, and the test also checks
/// that δ is a discretisation error, halving when dt halves (0.5 ms →
/// 0.25 ms), and that the run says it is the ideal case.
#[test]
fn theorem_1_l2_gain_bound_holds_in_the_ideal_case() {
    let ideal = |dt: f64| {
        let sc = paper_with(&[
            ("dt", &dt.to_string()),
            ("camera.rate_hz", &(1.0 / dt).to_string()),
            ("controller.accel_filter_s", "0.0"),
            ("controller.velocity", "exact"),
        ]);
        run(&sc).0
    };
    let coarse = ideal(0.0005);
    let fine = ideal(0.00025);
    for (f, g) in coarse.followers.iter().zip(&fine.followers) {
        let c = f.l2_gain.as_ref().expect("the paper's law");
        let cf = g.l2_gain.as_ref().unwrap();
        assert!(c.ideal_case && c.departures.is_empty(), "{}: {:?}", f.id, c.departures);
        let delta = c.balance_residual;
        assert_eq!(delta, c.lyapunov_change - c.lyapunov_rate_integral);
        let delta_fine = cf.balance_residual;
        println!(
            "{}: ∫ξ²‖s‖² = {:.6} ≤ γ²∫‖ω‖² + s(0)ᵀMs(0) = {:.6}; ΔV = {:.6}, ∫V̇ = {:.6}, δ = {delta:.2e} (dt/2: {delta_fine:.2e}, {:.1} % of lhs)",
            f.id,
            c.lhs,
            c.rhs,
            c.lyapunov_change,
            c.lyapunov_rate_integral,
            100.0 * delta_fine.abs() / cf.lhs
        );
        assert!(
            c.lhs <= c.rhs + 2.0 * delta.abs(),
            "{}: {} > {} + 2·{}",
            f.id,
            c.lhs,
            c.rhs,
            delta.abs()
        );
        let ratio = delta / delta_fine;
        assert!(
            (1.6..=2.6).contains(&ratio),
            "{}: δ does not shrink like dt (ratio {ratio})",
            f.id
        );
        // δ is small against the energy dissipated and shrinks with dt:
        // the balance (22) holds. Most of it is forward Euler's step of Ŵ,
        // which adds ‖ΔŴ‖²/(2η) to V at every step, η dt/2 ∫‖Ψ‖²‖s‖² dt in
        // all: about 0.1 % of lhs per unit of ‖Ψ‖² at dt = 1 ms. The
        // default grid's ‖Ψ‖² is ~80 near q(0) (the paper's 7 diagonal
        // nodes: ~2, where δ was ≤ 6 % of lhs at 1 ms), hence the finer
        // steps here: δ is up to 22 % of lhs at dt = 0.5 ms (F3, whose
        // transient is the smallest) and 11 % at 0.25 ms.
        assert!(delta.abs() < 0.3 * c.lhs, "{}: δ = {delta}", f.id);
    }
}

#[test]
fn a_default_run_is_not_theorem_1s_loop_and_says_how() {
    let (report, _) = run(&Scenario::paper());
    for f in &report.followers {
        let c = f.l2_gain.as_ref().expect("the paper's law");
        assert!(!c.ideal_case, "{}", f.id);
        for departure in ["sampled measurements", "V_o estimated", "qddot_r filtered"] {
            assert!(
                c.departures.iter().any(|d| d.starts_with(departure)),
                "{}: {:?}",
                f.id,
                c.departures
            );
        }
        assert!(c.statement.contains("not the theorem's bound"), "{}", c.statement);
    }
}

#[test]
fn latency_delivers_each_frame_exactly_k_frames_late() {
    let (_, prompt) = run(&Scenario::paper());
    let (report, late) = run(&paper_with(&[("noise.latency_frames", "5")]));
    // No measurement has arrived during the first five frames …
    for (t, samples) in &late[..5] {
        assert!(samples.iter().all(|s| s.m[2].is_nan()), "a target at t = {t}");
    }
    // … and the first to arrive is the one taken at t = 0.
    for (a, b) in prompt[0].1.iter().zip(&late[5].1) {
        assert!((a.m - b.m).norm() < 1e-9, "{:?} vs {:?}", a.m, b.m);
    }
    // 50 ms of delay against a 1 s servo time constant: still contained.
    for f in &report.followers {
        assert!(
            f.final_containment_error_m < 1e-3,
            "{}: {}",
            f.id,
            f.final_containment_error_m
        );
    }
}

#[test]
fn dropped_frames_are_counted_and_the_loop_rides_through_them() {
    let (report, _) = run(&paper_with(&[("noise.drop_prob", "0.3")]));
    let frames = report.timing.camera_frames as f64;
    let events = report
        .events
        .iter()
        .filter(|e| e.kind == sim::EventKind::FrameDropped)
        .count();
    assert_eq!(events, report.followers.iter().map(|f| f.dropped_frames).sum::<usize>());
    for f in &report.followers {
        // Binomial(2001, 0.3): mean 600, std 20.5; ±5 std.
        let p = f.dropped_frames as f64 / frames;
        assert!((p - 0.3).abs() < 5.0 * (0.3 * 0.7 / frames).sqrt(), "{}: {p}", f.id);
        assert!(
            f.final_containment_error_m < 1e-3,
            "{}: {}",
            f.id,
            f.final_containment_error_m
        );
    }
}

#[test]
fn predicting_between_frames_beats_holding_at_a_low_camera_rate() {
    let at_20_hz = |mode: &str| {
        run(&paper_with(&[
            ("camera.rate_hz", "20.0"),
            ("controller.between_frames", mode),
        ]))
        .0
    };
    let hold = at_20_hz("hold");
    let predict = at_20_hz("predict");
    for (h, p) in hold.followers.iter().zip(&predict.followers) {
        println!(
            "{}: RMS ‖e‖ last 10 s at 20 Hz: hold {:.4} px, predict {:.4} px",
            h.id, h.rms_image_error_last_half_px, p.rms_image_error_last_half_px
        );
        assert!(p.rms_image_error_last_half_px < h.rms_image_error_last_half_px);
    }
}

/// τ's standard deviation over the last 10 s and its peak |τ| after 5 s,
/// per follower and joint, from the frames' samples.
fn torque_spread(series: &[(f64, Vec<FollowerSample>)]) -> Vec<(f64, f64)> {
    let followers = series[0].1.len();
    (0..followers)
        .flat_map(|k| (0..2).map(move |j| (k, j)))
        .map(|(k, j)| {
            let last: Vec<f64> = series
                .iter()
                .filter(|(t, _)| *t >= 10.0)
                .map(|(_, f)| f[k].tau[j])
                .collect();
            let mean = last.iter().sum::<f64>() / last.len() as f64;
            let std = (last.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / last.len() as f64).sqrt();
            let peak = series
                .iter()
                .filter(|(t, _)| *t >= 5.0)
                .map(|(_, f)| f[k].tau[j].abs())
                .fold(0.0, f64::max);
            (std, peak)
        })
        .collect()
}

/// A torque made of frame impulses M Δq̇_r / dt doubles when dt halves; a
/// physical one does not. With 1 px of centroid jitter the raw backward
/// difference gave τ1 a std of 8.7–11.2 N·m at dt = 1 ms and 16.8–21.6 at
/// 0.5 ms; q̈_r filtered at the camera period makes the two agree.
#[test]
fn the_torque_does_not_depend_on_the_control_step_under_measurement_noise() {
    let at = |dt: &str| {
        let sc = paper_with(&[("dt", dt), ("noise.centroid_sigma_px", "1.0")]);
        torque_spread(&run(&sc).1)
    };
    let (coarse, fine) = (at("0.001"), at("0.0005"));
    for (k, (a, b)) in coarse.iter().zip(&fine).enumerate() {
        let (follower, joint) = (k / 2 + 1, k % 2 + 1);
        println!(
            "F{follower} τ{joint}: std {:.3} / {:.3} N·m, peak {:.2} / {:.2} N·m (dt = 1 / 0.5 ms)",
            a.0, b.0, a.1, b.1
        );
        assert!(
            (b.0 / a.0 - 1.0).abs() < 0.25,
            "F{follower} τ{joint} std: {} vs {}",
            a.0,
            b.0
        );
        assert!(
            (b.1 / a.1 - 1.0).abs() < 0.25,
            "F{follower} τ{joint} peak: {} vs {}",
            a.1,
            b.1
        );
        assert!(a.0 < 3.0, "F{follower} τ{joint} std {} N·m: frame impulses", a.0);
    }
    // The raw difference, for the record: the impulses are back.
    let raw = torque_spread(
        &run(&paper_with(&[
            ("noise.centroid_sigma_px", "1.0"),
            ("controller.accel_filter_s", "0.0"),
        ]))
        .1,
    );
    assert!(
        raw[0].0 > 3.0 * coarse[0].0,
        "raw {} vs filtered {}",
        raw[0].0,
        coarse[0].0
    );
}

#[test]
fn a_torque_limit_is_obeyed_counted_and_still_contains_the_followers() {
    // The noise-free run peaks at ~390 N·m in its first second and needs
    // under 17 N·m after 2 s.
    let sc = paper_with(&[("plant.torque_limit", "40.0"), ("noise.centroid_sigma_px", "1.0")]);
    let (report, series) = run(&sc);
    for (_, fs) in &series {
        for f in fs {
            assert!(f.tau.iter().all(|v| v.is_finite() && v.abs() <= 40.0), "{:?}", f.tau);
        }
    }
    assert!(report.followers.iter().map(|f| f.saturated_steps).sum::<usize>() > 0);
    assert!(report.events.iter().any(|e| e.kind == sim::EventKind::TorqueSaturated));
    for f in &report.followers {
        assert!(f.peak_torque_nm <= 40.0);
        assert!(f.hull_entry_time_s.is_some(), "{} never enters the hull", f.id);
        println!(
            "{}: {} saturated steps, containment {:.3} mm",
            f.id,
            f.saturated_steps,
            f.final_containment_error_m * 1e3
        );
    }
    // A slew-rate limit holds between any two steps.
    let sc = paper_with(&[("plant.torque_rate_limit", "2000.0"), ("duration", "2.0")]);
    let (report, series) = run(&sc);
    assert!(report.followers.iter().all(|f| f.saturated_steps > 0));
    for w in series.windows(2) {
        let dt = w[1].0 - w[0].0;
        for (a, b) in w[0].1.iter().zip(&w[1].1) {
            assert!((b.tau - a.tau).abs().max() <= 2000.0 * dt + 1e-9);
        }
    }
}
