//! Sensor models: image noise statistics and calibration error.

use stereoservo::sim::{self, Analytic};
use stereoservo::vision::noise::{ImageNoise, NoiseKey, Window, inverse_normal_cdf};

fn mean_std(v: &[u8]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn inverse_normal_cdf_matches_known_quantiles() {
    for (p, z) in [
        (0.5, 0.0),
        (0.975, 1.959963984540054),
        (0.8413447460685429, 1.0),
        (0.001, -3.090232306167813),
    ] {
        assert!(
            (inverse_normal_cdf(p) - z).abs() < 1e-8,
            "Φ⁻¹({p}) = {}",
            inverse_normal_cdf(p)
        );
    }
}

#[test]
fn image_noise_has_the_requested_spread_and_no_bias() {
    let mut noise = ImageNoise::new();
    let key = |frame| NoiseKey {
        seed: 1,
        frame,
        view: 0,
    };
    let window = Window::full(500);
    let mut img = vec![128u8; 4 * 200_000];
    noise.apply(&mut img, window, 5.0, 0.0, key(0));
    let rgb: Vec<u8> = img.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let (mean, std) = mean_std(&rgb);
    // Rounding to integers adds 1/12 to the variance.
    let expected = (25.0f64 + 1.0 / 12.0).sqrt();
    assert!((mean - 128.0).abs() < 0.02, "mean {mean}");
    assert!((std / expected - 1.0).abs() < 0.01, "std {std} vs {expected}");
    assert!(img.chunks_exact(4).all(|p| p[3] == 128), "alpha untouched");

    // Shot noise: variance = level × 255 / full well, in grey levels².
    let mut img = vec![200u8; 4 * 200_000];
    noise.apply(&mut img, window, 0.0, 5000.0, key(1));
    let rgb: Vec<u8> = img.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let (mean, std) = mean_std(&rgb);
    let expected = (200.0 * 255.0 / 5000.0 + 1.0 / 12.0f64).sqrt();
    assert!((mean - 200.0).abs() < 0.05, "mean {mean}");
    assert!((std / expected - 1.0).abs() < 0.02, "std {std} vs {expected}");
}

/// A calibration error (f̂ ≠ f, B̂ ≠ B) with a taught set-point (the
/// default) still puts every follower on its target; with the `model`
/// set-point it is a set-point error, which the image error does not show.
#[test]
fn a_taught_set_point_makes_calibration_errors_harmless_and_a_model_one_does_not() {
    let run = |key: &str, scale: f64, desired: &str| {
        let sc = crate::common::paper_with(&[(key, &scale.to_string()), ("controller.desired", desired)]);
        sim::run(&sc, &mut Analytic::new(0), &mut Vec::new()).unwrap()
    };
    let exact = run("noise.focal_scale", 1.0, "taught");
    for (key, scale) in [
        ("noise.focal_scale", 0.95),
        ("noise.focal_scale", 1.05),
        ("noise.baseline_scale", 0.9),
        ("noise.baseline_scale", 1.1),
    ] {
        let taught = run(key, scale, "taught");
        let model = run(key, scale, "model");
        for ((t, m), e) in taught.followers.iter().zip(&model.followers).zip(&exact.followers) {
            println!(
                "{key} = {scale}, {}: containment {:.3} mm taught, {:.3} mm model (calibrated {:.3} mm; final |e| {:.3} px model)",
                t.id,
                t.final_containment_error_m * 1e3,
                m.final_containment_error_m * 1e3,
                e.final_containment_error_m * 1e3,
                m.final_image_error_px
            );
            assert!(
                t.final_containment_error_m <= 3e-3,
                "{key} = {scale}, {}: taught {} m",
                t.id,
                t.final_containment_error_m
            );
            // With a focal-length error the model set-point's controller
            // still zeroes its own image error (a baseline error leaves
            // some: σ_d = f B̂/Z_d is not where the target can appear)…
            if key == "noise.focal_scale" {
                assert!(m.final_image_error_px < 1.0);
            }
            // …but m_d computed with f̂ is not where the own marker is seen.
            assert!(
                m.final_containment_error_m > 2.0 * e.final_containment_error_m,
                "{key} = {scale}, {}",
                m.id
            );
        }
    }
}

/// Keeps every time-series row's joint angles and rates.
#[derive(Default)]
struct Joints(Vec<Vec<(nalgebra::Vector2<f64>, nalgebra::Vector2<f64>)>>);

impl sim::SampleSink for Joints {
    fn sample(&mut self, s: &sim::Sample) -> stereoservo::Result<()> {
        self.0.push(s.followers.iter().map(|f| (f.q, f.qdot)).collect());
        Ok(())
    }
}

/// With 4096-count encoders the controller, and the log, get the angle
/// to the count and a rate differentiated from it, and `paper` still
/// converges (analytic, judged over [20, 40] s); angle noise alone moves
/// the logged angles off the counts' grid; a count below 4 is refused.
#[test]
fn with_4096_count_encoders_the_logged_angles_are_counts_and_paper_converges() {
    use crate::common::paper_with;
    let sc = paper_with(&[("plant.encoder_counts_per_rev", "4096"), ("duration", "40.0")]);
    let mut joints = Joints::default();
    let report = sim::run(&sc, &mut Analytic::new(sc.seed()), &mut joints).expect("the run converges");
    let step = std::f64::consts::TAU / 4096.0;
    for row in &joints.0 {
        for (q, _) in row {
            for a in q.iter() {
                assert!((a / step - (a / step).round()).abs() < 1e-6, "q = {a} is not a count");
            }
        }
    }
    // The rate is differentiated, not the truth: it moves in the counts'
    // steps, so it is seldom exactly what the plant's state says.
    let late = &joints.0[joints.0.len() / 2..];
    assert!(late.iter().flatten().any(|(_, qdot)| qdot.norm() > 0.0));
    for f in &report.followers {
        let rms = f.steady.containment_rms_m.expect("a window of frames");
        assert!(rms < 1.0e-3, "{}: {:.3} mm RMS with 4096 counts", f.id, rms * 1e3);
        assert_eq!(f.steady.time_in_hull, Some(1.0), "{} leaves the hull", f.id);
    }

    let noisy = paper_with(&[("plant.encoder_noise_rad", "1e-4"), ("duration", "2.0")]);
    let mut joints = Joints::default();
    sim::run(&noisy, &mut Analytic::new(noisy.seed()), &mut joints).expect("the run converges");
    let off_grid = joints
        .0
        .iter()
        .flatten()
        .any(|(q, _)| (q[0] / step - (q[0] / step).round()).abs() > 1e-3);
    assert!(off_grid, "noise alone does not quantise");

    let refused = (stereoservo::Scenario::paper().with_set("plant.encoder_counts_per_rev", "2"))
        .unwrap_err()
        .to_string();
    assert!(
        refused.contains("plant.encoder_counts_per_rev") && refused.contains("4..="),
        "{refused}"
    );
}

/// Kinematic and hand-eye calibration errors reach the follower's own
/// computations (its runs differ from the exact ones, but for a camera
/// height error, which only a model m_d sees) and, with a taught
/// set-point, leave every follower within 0.05 mm of the exact run's
/// steady error (analytic, 30 s, judged over [15, 30] s); a believed
/// camera offset moves a model set-point by centimetres, a link-length
/// error does not (m_d depends on the mount alone); a believed camera
/// behind the tip's other side is refused.
#[test]
fn link_length_and_camera_offset_errors_are_believed_and_a_taught_set_point_absorbs_them() {
    use crate::common::paper_with;
    let worst = |sets: &[(&str, &str)], desired: &str| {
        let mut all = vec![
            ("duration", "30.0"),
            ("metrics.window", "[15.0]"),
            ("controller.desired", desired),
        ];
        all.extend_from_slice(sets);
        let sc = paper_with(&all);
        let r = sim::run(&sc, &mut Analytic::new(0), &mut Vec::new()).unwrap();
        r.followers
            .iter()
            .map(|f| f.steady.containment_rms_m.expect("a window"))
            .fold(0.0, f64::max)
    };
    let exact = worst(&[], "\"taught\"");
    for set in [
        ("noise.link_length_scale", "[1.1, 1.0]"),
        ("noise.link_length_scale", "[1.0, 0.9]"),
        ("noise.camera_offset_error_m", "[0.03, 0.0]"),
        ("noise.camera_offset_error_m", "[0.0, 0.03]"),
    ] {
        let taught = worst(&[set], "\"taught\"");
        // The believed camera height shifts every believed pose along the
        // vertical, which the planar arms' J_i does not see and placing a
        // point and taking it back cancels: only a model m_d feels it, and
        // a taught one holds the model's for its first second (what is
        // left of that by 15 s is under a micrometre).
        let vertical_only = set.1 == "[0.0, 0.03]";
        if vertical_only {
            assert!(
                (taught - exact).abs() < 1e-6,
                "{set:?}: taught {taught} m against {exact} m"
            );
        } else {
            assert_ne!(taught, exact, "{set:?}: a believed link or Z_d error changes nothing");
        }
        assert!(
            (taught - exact).abs() < 0.05e-3,
            "{set:?}: taught {taught} m against {exact} m"
        );
        let model = worst(&[set], "\"model\"");
        if set.0 == "noise.camera_offset_error_m" {
            assert!(model > 0.03, "{set:?}: model m_d {model} m");
        } else {
            assert!(
                (model - taught).abs() < 1e-6,
                "{set:?}: model {model} m, taught {taught} m"
            );
        }
    }
    let refused = (stereoservo::Scenario::paper().with_set("noise.camera_offset_error_m", "[-0.4, 0.0]"))
        .unwrap_err()
        .to_string();
    assert!(
        refused.contains("noise.camera_offset_error_m") && refused.contains("Ẑ_d"),
        "{refused}"
    );
}

/// A focal-length error is believed everywhere the vision side maps
/// pixels: with `wide_lens` and f̂ = 1.05 f the extractor's undistortion
/// table is the believed lens through f̂ (not through the true f), and the
/// taught set-point still brings every follower into the hull (analytic,
/// which measures through the same tables, 30 s judged over [15, 30] s).
#[test]
fn with_a_focal_error_the_undistortion_uses_the_believed_focal_length_and_taught_followers_converge() {
    use stereoservo::vision::lens::undistort_pixel;
    use stereoservo::vision::undistort::rig_maps;
    let sc = crate::common::with(
        &stereoservo::Scenario::load("wide_lens").unwrap(),
        &[
            ("noise.focal_scale", "1.05"),
            ("duration", "30.0"),
            ("metrics.window", "[15.0]"),
        ],
    );
    let rig = sc.rig_calibration();
    let f = sc.intrinsics().focal_px;
    assert_eq!(rig.assumed.focal_px, 1.05 * f);
    let maps = rig_maps(&rig).expect("a lens: tables");
    let lens = rig.assumed_lens[0];
    assert!(!lens.is_none(), "wide_lens has a lens");
    let mut truth_f = rig.assumed;
    truth_f.focal_px = f;
    for (u, v) in [(20u32, 30u32), (320, 320), (600, 610)] {
        let (got, _) = maps[0].at(u, v);
        let want = undistort_pixel(&rig.assumed, &lens, u as f64, v as f64).unwrap();
        let with_true_f = undistort_pixel(&truth_f, &lens, u as f64, v as f64).unwrap();
        assert_eq!(got, want, "pixel ({u}, {v})");
        if (u, v) != (320, 320) {
            assert!((got[0] - with_true_f[0]).abs() + (got[1] - with_true_f[1]).abs() > 0.01);
        }
    }
    let r = sim::run(&sc, &mut Analytic::new(0), &mut Vec::new()).unwrap();
    for fr in &r.followers {
        assert_eq!(fr.steady.time_in_hull, Some(1.0), "{} leaves the hull", fr.id);
        let rms = fr.steady.containment_rms_m.unwrap();
        assert!(rms < 1e-3, "{}: {:.3} mm", fr.id, rms * 1e3);
    }
}
