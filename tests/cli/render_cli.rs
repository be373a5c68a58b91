//! `stereoservo render`, `--frames` and `bench`: their files, and refused
//! render requests (exit 2).

use std::process::Output;

use crate::common::{self, PAPER, stereoservo, stereoservo_with_env};

fn render_with(text: &str, extra: &[&str]) -> (Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("out");
    let mut args = vec![
        "render",
        "--scenario",
        path.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    (stereoservo(&args), dir)
}

#[test]
fn render_writes_every_view_the_overview_and_the_ground_truth() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frame");
    let o = stereoservo(&["render", "--t", "5", "--quiet", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["F1", "F2", "F3", "F4"] {
        for side in ["left", "right"] {
            let img = stereoservo::record::png::read_png(&out.join(format!("{f}_{side}.png"))).unwrap();
            assert_eq!((img.width, img.height), (640, 640));
        }
    }
    let overview = stereoservo::record::png::read_png(&out.join("overview.png")).unwrap();
    assert_eq!((overview.width, overview.height), (800, 800));
    let features: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("features.json")).unwrap()).unwrap();
    let views = features["views"].as_array().unwrap();
    assert_eq!(views.len(), 8);
    let f1_left = &views[0];
    assert_eq!(f1_left["follower"], "F1");
    assert_eq!(f1_left["camera"], "left");
    let markers = f1_left["markers"].as_array().unwrap();
    for key in ["robot", "truth_u", "truth_v", "truth_radius_px", "u", "v", "area_px"] {
        assert!(markers[0].get(key).is_some(), "features.json lacks {key}");
    }
    // A follower's own marker sits at m_d: (cx − 120, cy) in its left view.
    let own = markers.iter().find(|m| m["robot"] == "F1").expect("own marker listed");
    assert_eq!(own["own"], true);
    // The extractor agrees with the truth to a few hundredths of a pixel.
    assert!((own["u"].as_f64().unwrap() - own["truth_u"].as_f64().unwrap()).abs() < 0.05);
    assert!((own["v"].as_f64().unwrap() - own["truth_v"].as_f64().unwrap()).abs() < 0.05);
    assert!((own["truth_u"].as_f64().unwrap() - 199.5).abs() < 1e-9);
    assert!((own["truth_v"].as_f64().unwrap() - 319.5).abs() < 1e-9);
    // Its image is an ellipse a little larger than f r / Z_d = 10.67 px,
    // being 0.09 m below the optical axis.
    let radius = own["truth_radius_px"].as_f64().unwrap();
    assert!((10.67..10.67 * 1.05).contains(&radius), "{radius}");
}

#[test]
fn impossible_image_sizes_and_focal_lengths_exit_2() {
    let (o, _d) = render_with(&PAPER.replacen("width = 640", "width = 0", 1), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("`camera.width`"));
    let (o, _d) = render_with(&PAPER.replacen("focal_px = 400.0", "focal_px = -400.0", 1), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("`camera.focal_px` must be > 0"));
    let (o, _d) = render_with(&PAPER.replacen("focal_px = 400.0", "focal_px = 0.0", 1), &[]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn an_image_larger_than_the_adapter_allows_exits_2() {
    let Some(ctx) = common::gpu() else { return };
    let too_wide = ctx.device.limits().max_texture_dimension_2d + 1;
    drop(ctx);
    let (o, _d) = render_with(&PAPER.replacen("width = 640", &format!("width = {too_wide}"), 1), &[]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&too_wide.to_string()), "{err}");
}

#[test]
fn an_unsupported_sample_count_exits_2() {
    let Some(ctx) = common::gpu() else { return };
    let flags = ctx
        .adapter
        .get_texture_format_features(stereoservo::render::COLOUR_FORMAT)
        .flags;
    drop(ctx);
    // 3 is never a sample count; 8 is refused where the adapter lacks it
    // (llvmpipe's GL backend offers 1, 2 and 4).
    let (o, _d) = render_with(PAPER, &["--msaa", "3"]);
    assert_eq!(o.status.code(), Some(2));
    if !flags.sample_count_supported(8) {
        let (o, _d) = render_with(PAPER, &["--msaa", "8"]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("MSAA ×8 is not supported"), "{err}");
    } else {
        eprintln!("this adapter supports MSAA ×8; the refusal of ×8 is checked where it does not");
    }
}

#[test]
fn a_forced_backend_without_an_adapter_says_what_was_tried() {
    let dir = tempfile::tempdir().unwrap();
    // No Metal on Linux, no GL or Vulkan on macOS: pick one that is absent.
    let absent = if cfg!(target_os = "macos") { "gl" } else { "metal" };
    let args = ["render", "--quiet", "--out", dir.path().to_str().unwrap()];
    let o = stereoservo_with_env(&args, &[("STEREOSERVO_BACKEND", absent)]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no GPU adapter found (backends tried: "), "{err}");
    assert!(err.contains("llvmpipe") && err.contains("lavapipe"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let o = stereoservo_with_env(&args, &[("STEREOSERVO_BACKEND", "glide")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("STEREOSERVO_BACKEND=\"glide\""));
}

#[test]
fn frames_are_written_as_consecutive_image_sequences() {
    let Some(_ctx) = common::gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = stereoservo(&[
        "run",
        "--frames",
        "--image-every",
        "5",
        "--duration",
        "0.2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Camera frames 0, 5, 10, 15, 20 of t = 0 … 0.2 s → sequences 000000–000004.
    for k in 0..5 {
        for name in ["F1_left", "F4_right", "overview"] {
            let p = out.join("frames").join(format!("{name}_{k:06}.png"));
            assert!(p.exists(), "{} missing", p.display());
        }
    }
    assert!(!out.join("frames/F1_left_000005.png").exists());
    let o = stereoservo(&[
        "run",
        "--frames",
        "--measure",
        "analytic",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_json_has_every_contract_key_measured() {
    if common::gpu().is_none() {
        return;
    }
    let o = stereoservo(&[
        "bench",
        "--json",
        "--render-frames",
        "2",
        "--analytic-seconds",
        "0.2",
        "--rendered-seconds",
        "0.05",
        "--repeats",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object on stdout");
    assert!(v["adapter"]["name"].as_str().is_some_and(|n| !n.is_empty()));
    for key in [
        "views_per_s",
        "views_per_s_no_readback",
        "extract_cpu_ms_per_frame",
        "extract_cpu_ms_per_view",
        "extract_gpu_ms_per_view",
        "analytic_follower_steps_per_s",
        "realtime_factor_paper_rendered",
        "realtime_factor_paper_rendered_no_roi",
        "realtime_factor_large_rendered",
        "realtime_factor_large_rendered_no_roi",
        "views_per_s_roi",
        "views_per_s_roi_no_readback",
        "views_per_s_rolling",
        "views_per_s_rolling_no_readback",
        "views_per_s_roi_rolling",
        "views_per_s_roi_rolling_no_readback",
        "realtime_factor_paper_rendered_rolling",
        "ms_per_view_paper_rendered_rolling",
        "extract_cpu_ms_per_view_roi",
        "ms_per_view_paper_rendered_no_roi",
        "ms_per_view_large_rendered_no_roi",
        "roi_full_view_fraction_paper",
        "roi_full_view_fraction_large",
        "roi_full_as_windows_fraction_paper",
        "roi_full_as_windows_fraction_large",
        "realtime_factor_paper_latency1_pipelined",
        "realtime_factor_paper_latency1_unpipelined",
        "extract_gpu_ms_per_frame",
        "peak_rss_mb",
    ] {
        let x = v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing or not a number: {v}"));
        assert!(x.is_finite() && x > 0.0, "{key} = {x}");
    }
    // The round-1 names carry the same figures as the names per view.
    assert_eq!(v["extract_cpu_ms_per_frame"], v["extract_cpu_ms_per_view"]);
    assert_eq!(v["extract_gpu_ms_per_frame"], v["extract_gpu_ms_per_view"]);
}
