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
    assert!(report.events.is_empty(), "{:?}", report.events);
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
/// ξ² = 2K_v, in the ideal case (exact measurement at every control step).
///
/// The proof integrates V̇ of (22); the simulation is discrete (RK4 with τ
/// held over a step, q̈_r by backward difference, Euler adaptation), so
/// V(T) − V(0) = ∫V̇ dt + δ with a discretisation residual δ. The bound then
/// reads lhs ≤ rhs + 2|δ|: that is the tolerance, and the test also checks
/// that δ is a discretisation error, halving when dt halves.
#[test]
fn theorem_1_l2_gain_bound_holds_in_the_ideal_case() {
    let ideal = |dt: f64| {
        let sc = paper_with(&[("dt", &dt.to_string()), ("camera.rate_hz", &(1.0 / dt).to_string())]);
        run(&sc).0
    };
    let coarse = ideal(0.001);
    let fine = ideal(0.0005);
    for (f, g) in coarse.followers.iter().zip(&fine.followers) {
        let c = f.l2_gain;
        let delta = c.lyapunov_change - c.lyapunov_rate_integral;
        let delta_fine = g.l2_gain.lyapunov_change - g.l2_gain.lyapunov_rate_integral;
        println!(
            "{}: ∫ξ²‖s‖² = {:.6} ≤ γ²∫‖ω‖² + s(0)ᵀMs(0) = {:.6}; ΔV = {:.6}, ∫V̇ = {:.6}, δ = {delta:.2e} (dt/2: {delta_fine:.2e})",
            f.id, c.lhs, c.rhs, c.lyapunov_change, c.lyapunov_rate_integral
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
            (1.6..=2.4).contains(&ratio),
            "{}: δ does not shrink like dt (ratio {ratio})",
            f.id
        );
        // δ is small against the energy dissipated (≤ 6 % at dt = 1 ms, F3,
        // whose transient is the smallest): the balance (22) holds.
        assert!(delta.abs() < 0.1 * c.lhs, "{}: δ = {delta}", f.id);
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
