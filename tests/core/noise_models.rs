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
