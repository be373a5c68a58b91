//! What the statistics report of the controller: steady-state figures
//! from the ground truth over whole leader periods, the true image error
//! beside the measured one, and the three paths a measurement's noise
//! takes into the loop (set-point, feedback, feed-forward) taken apart.

use stereoservo::Scenario;
use stereoservo::sim::{self, Analytic, FollowerSample, RunReport};

use crate::common::paper_with;

fn run(scenario: &Scenario) -> (RunReport, Vec<(f64, Vec<FollowerSample>)>) {
    let mut series = Vec::new();
    let report = sim::run(scenario, &mut Analytic::new(scenario.seed()), &mut series).expect("run succeeds");
    (report, series)
}

/// The worst follower's steady RMS containment error, m.
fn worst_steady_rms(report: &RunReport) -> f64 {
    report
        .followers
        .iter()
        .map(|f| f.steady.containment_rms_m.expect("the window has figures"))
        .fold(0.0, f64::max)
}

#[test]
fn the_default_paper_run_of_62_s_stays_within_half_a_millimetre_over_20_to_62_s() {
    // A whole period of both leaders (20.9 s and 41.9 s) after the
    // transient: the window paper.toml declares, from 20 s to the end.
    let (report, series) = run(&paper_with(&[("duration", "62.0")]));
    assert_eq!(report.metrics_window_s, [20.0, 62.0]);
    let worst = worst_steady_rms(&report);
    println!("worst steady RMS over [20, 62] s: {:.4} mm", worst * 1e3);
    for f in &report.followers {
        println!(
            "{}: RMS {:.4} mm, p95 {:.4} mm, max {:.4} mm, in the hull {:.3}, true |e| {:.4} px",
            f.id,
            f.steady.containment_rms_m.unwrap() * 1e3,
            f.steady.containment_p95_m.unwrap() * 1e3,
            f.steady.containment_max_m.unwrap() * 1e3,
            f.steady.time_in_hull.unwrap(),
            f.steady.image_error_rms_px.unwrap()
        );
        assert_eq!(f.steady.time_in_hull, Some(1.0), "{} leaves the hull", f.id);
    }
    assert!(worst <= 0.5e-3, "{} m", worst);
    // The figures are those of the time series' frames in the window.
    let k = report.followers.len() - 1;
    let errors: Vec<f64> = series
        .iter()
        .filter(|(t, _)| (20.0 - 1e-9..=62.0 + 1e-9).contains(t))
        .map(|(_, s)| s[k].containment_error)
        .collect();
    assert_eq!(errors.len(), 4201);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!((rms - report.followers[k].steady.containment_rms_m.unwrap()).abs() < 1e-15);
}

#[test]
fn the_true_image_error_is_not_the_jitter_the_measured_one_carries() {
    // A law that is exact but for the measurement (velocity-controlled
    // joints, the true V_o): what is left of ‖e‖ under 1 px of jitter is
    // the sensor's, and the true image error shows the controller's.
    let sc = paper_with(&[
        ("duration", "10.0"),
        ("metrics.window", "[5.0]"),
        ("controller.law", "\"kinematic\""),
        ("controller.velocity", "\"exact\""),
        ("noise.centroid_sigma_px", "1.0"),
    ]);
    let (report, _) = run(&sc);
    for f in &report.followers {
        let (true_rms, measured) = (
            f.steady.image_error_rms_px.unwrap(),
            f.steady.measured_image_error_rms_px.unwrap(),
        );
        println!("{}: true RMS ‖e‖ {true_rms:.3} px, measured {measured:.3} px", f.id);
        assert!(true_rms <= measured / 3.0, "{}: {true_rms} vs {measured}", f.id);
    }
}

/// Joint angles of every follower at every frame.
fn joint_angles(series: &[(f64, Vec<FollowerSample>)]) -> Vec<f64> {
    series
        .iter()
        .flat_map(|(_, s)| s.iter().flat_map(|f| [f.q[0], f.q[1]]))
        .collect()
}

fn largest_difference(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn the_three_noise_paths_given_the_truth_give_the_noise_free_trajectory_and_each_alone_does_not() {
    let exact = [("duration", "4.0"), ("controller.velocity", "\"exact\"")];
    let (_, noise_free) = run(&paper_with(&exact));
    let reference = joint_angles(&noise_free);
    let jitter = ("noise.centroid_sigma_px", "1.0");
    let paths = [
        ("controller.desired", "\"true\""),
        ("controller.feedback", "\"true\""),
        ("controller.velocity", "\"exact\""),
    ];
    let all = paper_with(&[("duration", "4.0"), jitter, paths[0], paths[1], paths[2]]);
    let d = largest_difference(&joint_angles(&run(&all).1), &reference);
    println!("all three true: {d:.2e} rad from the noise-free run");
    assert!(d <= 1e-9, "{d} rad");
    for path in paths {
        let alone = paper_with(&[("duration", "4.0"), jitter, path]);
        let d = largest_difference(&joint_angles(&run(&alone).1), &reference);
        println!("{} = {} alone: {d:.2e} rad", path.0, path.1);
        assert!(d > 1e-6, "{} alone gives the noise-free trajectory ({d} rad)", path.0);
    }
}
