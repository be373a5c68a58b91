//! Lenses on the command line: bad coefficients refused naming the key
//! (in a file and through `--set`), the `wide_lens` built-in's outputs
//! (features.json's distorted fields, run.mcap's D), and the analytic
//! loop through a wrong assumed lens or principal point.

use crate::common::{self, edited, refused};

const WIDE_LENS: &str = include_str!("../../scenarios/wide_lens.toml");

#[test]
fn bad_lens_coefficients_are_refused_naming_the_key() {
    let camera = |line: &str| edited(&[("rate_hz", &format!("rate_hz = 100.0\n{line}"))]);
    let noise = |line: &str| edited(&[("latency_frames", &format!("latency_frames = 0\n{line}"))]);
    // The distorted radius turns back inside the image (k1 = −0.6 at f = 400 px).
    refused(
        &camera("distortion = [-0.6, 0.0, 0.0, 0.0, 0.0]"),
        &["camera.distortion", "not monotonic"],
    );
    refused(
        &camera("distortion = [nan, 0.0, 0.0, 0.0, 0.0]"),
        &["camera.distortion", "finite"],
    );
    refused(&camera("distortion = [-0.1, 0.0]"), &["distortion", "length 5"]);
    refused(&camera("distortion = \"barrel\""), &["distortion"]);
    // Tangential terms alone can fold the image.
    refused(
        &camera("distortion_right = [0.0, 0.0, 0.5, 0.0, 0.0]"),
        &["camera.distortion_right"],
    );
    refused(
        &noise("assumed_distortion = [-0.6, 0.0, 0.0, 0.0, 0.0]"),
        &["noise.assumed_distortion", "not monotonic"],
    );
    refused(
        &noise("principal_point_error = [inf, 0.0]"),
        &["noise.principal_point_error"],
    );
    refused(
        &noise("principal_point_error = [1.0]"),
        &["principal_point_error", "length 2"],
    );
    // Moments are image-plane sums: the GPU extraction cannot undistort.
    let gpu = WIDE_LENS.replacen("extract = \"auto\"", "extract = \"gpu\"", 1);
    refused(&gpu, &["render.extract", "lens"]);
    // The same through --set, exit 2 naming the key.
    let o = common::stereoservo(&[
        "check",
        "--scenario",
        "wide_lens",
        "--set",
        "camera.distortion=[-0.6, 0, 0, 0, 0]",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));
    assert!(
        common::stderr(&o).contains("camera.distortion"),
        "{}",
        common::stderr(&o)
    );
}

#[test]
fn wide_lens_renders_with_distorted_truth_and_its_lens_in_the_calibration() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = common::stereoservo(&["render", "--scenario", "wide_lens", "--quiet", "--out", out]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("features.json")).unwrap()).unwrap();
    let mut found = 0;
    for view in f["views"].as_array().unwrap() {
        for m in view["markers"].as_array().unwrap() {
            let num = |k: &str| m[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {m}"));
            let (tu, tv, du, dv) = (
                num("truth_u"),
                num("truth_v"),
                num("truth_distorted_u"),
                num("truth_distorted_v"),
            );
            // Barrel: the lens pulls every point towards the centre.
            let (cx, cy) = (319.5, 319.5);
            assert!(
                (du - cx).hypot(dv - cy) <= (tu - cx).hypot(tv - cy) + 1e-9,
                "not barrel: {m}"
            );
            if m["u"].is_number() && m["distorted_u"].is_number() {
                found += 1;
            }
        }
    }
    assert!(found >= 20, "too few markers extracted: {found}");

    // A pinhole scenario's features.json has no distorted fields.
    let o = common::stereoservo(&["render", "--quiet", "--force", "--out", out]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("features.json")).unwrap();
    assert!(
        !text.contains("distorted"),
        "pinhole features.json grew distorted fields"
    );
}

/// Final containment errors (mm) of an analytic `wide_lens` run with `sets`.
fn analytic_errors_mm(sets: &[&str]) -> Vec<f64> {
    let mut args = vec!["--measure", "analytic", "--scenario", "wide_lens"];
    for s in sets {
        args.extend(["--set", s]);
    }
    common::run_containment(&args)
        .into_iter()
        .map(|(_, e, _)| e * 1e3)
        .collect()
}

#[test]
fn the_analytic_loop_through_the_right_lens_matches_the_pinhole_and_a_wrong_one_does_not() {
    let lens = analytic_errors_mm(&[]);
    let pinhole = analytic_errors_mm(&["camera.distortion=[0, 0, 0, 0, 0]"]);
    let wrong_lens = analytic_errors_mm(&["noise.assumed_distortion=[0, 0, 0, 0, 0]"]);
    let wrong_centre = analytic_errors_mm(&["noise.principal_point_error=[5.0, 0.0]"]);
    println!(
        "wide_lens analytic, final containment mm: lens {lens:.3?}, pinhole {pinhole:.3?}, assumed pinhole {wrong_lens:.3?}, c off by 5 px {wrong_centre:.3?}"
    );
    for (a, b) in lens.iter().zip(&pinhole) {
        assert!((a - b).abs() < 1e-6, "the right lens is not the pinhole: {a} vs {b} mm");
    }
    let worst = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst(&wrong_lens) > 2.0 * worst(&lens) + 1.0,
        "a wrong lens changed nothing: {wrong_lens:?}"
    );
    assert!(
        worst(&wrong_centre) != worst(&lens),
        "a wrong principal point changed nothing"
    );
}
