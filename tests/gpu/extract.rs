//! The extractor on rendered frames: accuracy against the exact projection
//! of the marker centres, scatter under pixel noise against the
//! Cramér–Rao bound, and stereo matching.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use stereoservo::Scenario;
use stereoservo::render::camera::stereo_views;
use stereoservo::render::scene::marker_colour;
use stereoservo::render::{Renderer, Scene};
use stereoservo::scenario::RenderOptions;
use stereoservo::vision::extract::{Extractor, ExtractorParams};
use stereoservo::vision::image::ImageRgba;
use stereoservo::vision::truth::ViewTruth;

use crate::common;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Whether marker `m` of view `view` is unoccluded and wholly inside the
/// image: no other marker's ellipse comes within 2 px of it.
fn isolated(view: &ViewTruth, k: usize, w: u32, h: u32) -> bool {
    let m = &view.markers[k];
    let reach = m.semi_major_px + 2.0;
    if m.ellipse_u - reach < 0.0
        || m.ellipse_v - reach < 0.0
        || m.ellipse_u + reach > (w - 1) as f64
        || m.ellipse_v + reach > (h - 1) as f64
    {
        return false;
    }
    view.markers.iter().enumerate().all(|(j, o)| {
        j == k
            || ((o.ellipse_u - m.ellipse_u).powi(2) + (o.ellipse_v - m.ellipse_v).powi(2)).sqrt()
                > m.semi_major_px + o.semi_major_px + 2.0
    })
}

#[test]
fn extracted_centres_match_the_true_projections_over_200_random_states() {
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    let intr = *sc.intrinsics();
    let opts = RenderOptions {
        msaa: 1,
        ..RenderOptions::default()
    };
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, 8, &opts).unwrap();
    let palette: Vec<[u8; 3]> = (0..sc.robot_count()).map(marker_colour).collect();
    let mut extractor = Extractor::new(ExtractorParams::default(), palette);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut errors = [Vec::new(), Vec::new()];
    let mut sigma_errors = Vec::new();
    for _ in 0..200 {
        let world = common::random_world(&sc, &mut rng, 0.3);
        let scene = Scene::from_world(&sc, &world);
        let views = stereo_views(&intr, sc.mount().baseline, &world.cameras);
        let images = renderer.render(&ctx, &scene, &views).unwrap();
        let truth = crate::truth(&sc, &world);
        let blobs: Vec<_> = images
            .iter()
            .map(|img| {
                extractor.extract(
                    &ImageRgba {
                        width: img.width,
                        height: img.height,
                        data: &img.rgba,
                    },
                    &intr,
                )
            })
            .collect();
        for pair in 0..sc.followers().len() {
            // Per robot: extracted u and true u in the left camera.
            let mut left_u: Vec<(usize, f64, f64)> = Vec::new();
            for side in 0..2 {
                let view = &truth[2 * pair + side];
                for (k, m) in view.markers.iter().enumerate() {
                    if m.truth_radius_px < 5.0 || !isolated(view, k, intr.width, intr.height) {
                        continue;
                    }
                    let robot = m.robot;
                    let blob = blobs[2 * pair + side]
                        .iter()
                        .find(|b| b.robot == robot)
                        .expect("an isolated marker is found");
                    errors[side].push(((blob.u - m.truth_u).powi(2) + (blob.v - m.truth_v).powi(2)).sqrt());
                    if side == 0 {
                        left_u.push((m.robot, blob.u, m.truth_u));
                    } else if let Some((_, ul, tl)) = left_u.iter().find(|(r, _, _)| *r == m.robot) {
                        sigma_errors.push(((ul - blob.u) - (tl - m.truth_u)).abs());
                    }
                }
            }
        }
    }
    for (side, e) in errors.iter_mut().enumerate() {
        let n = e.len();
        let mean = e.iter().sum::<f64>() / n as f64;
        let p99 = percentile(e, 0.99);
        println!(
            "{} camera: {n} markers, |extracted − truth| mean {mean:.4} px, p99 {p99:.4} px, max {:.4}",
            ["left", "right"][side],
            e[n - 1]
        );
        assert!(n >= 400, "too few isolated markers: {n}");
        assert!(mean <= 0.05, "mean error {mean} px");
        assert!(p99 <= 0.2, "99th percentile {p99} px");
    }
    let sigma_mean = sigma_errors.iter().sum::<f64>() / sigma_errors.len() as f64;
    println!(
        "σ = x1 − x2: {} pairs, |error| mean {sigma_mean:.4} px",
        sigma_errors.len()
    );
    assert!(sigma_mean <= 0.05);
}

/// The renderer's coverage model (`fs_marker` in scene.wgsl) at pixel
/// (u, v) for a sphere seen along unit `axis` with angular radius asin(s).
fn coverage_model(
    intr: &stereoservo::vision::camera::Intrinsics,
    axis: &nalgebra::Vector3<f64>,
    sin_a: f64,
    u: f64,
    v: f64,
) -> f64 {
    let d = nalgebra::Vector3::new(u - intr.cx, v - intr.cy, intr.focal_px);
    let cos2 = 1.0 - sin_a * sin_a;
    let ad = axis.dot(&d);
    let q = cos2 * d.norm_squared() - ad * ad;
    let g = 2.0 * (cos2 * d.xy() - ad * axis.xy());
    (0.5 - q / g.norm()).clamp(0.0, 1.0)
}

/// Centroid scatter under additive Gaussian pixel noise against the
/// Cramér–Rao bound. Model: every channel of pixel i is
/// p_ik = α_i(u0, v0) c_k + γ_i + n_ik, n ~ N(0, σ²) i.i.d., with the grey
/// level γ_i of each pixel unknown (background, links and posts of any
/// shade). Only the part of c orthogonal to grey carries position, so the
/// Fisher information is F = (|c|² − (Σc)²/3)/σ² · Σ_i ∇α_i ∇α_iᵀ with
/// ∇α_i = ∂α_i/∂(u0, v0), here from the renderer's own coverage model, and
/// var(û0) ≥ (F⁻¹)_uu, var(v̂0) ≥ (F⁻¹)_vv.
#[test]
fn centroid_scatter_under_pixel_noise_is_within_1_5_times_the_cramer_rao_bound() {
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    let intr = *sc.intrinsics();
    let world = stereoservo::sim::world_at(&sc, 5.0).unwrap();
    let opts = RenderOptions {
        msaa: 1,
        ..RenderOptions::default()
    };
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, 8, &opts).unwrap();
    let views = stereo_views(&intr, sc.mount().baseline, &world.cameras);
    let clean = renderer.render(&ctx, &Scene::from_world(&sc, &world), &views).unwrap()[0].clone();
    let truth = crate::truth(&sc, &world);
    let view = &truth[0];
    let k = (0..view.markers.len())
        .find(|&k| {
            !view.markers[k].own && view.markers[k].truth_radius_px >= 5.0 && isolated(view, k, intr.width, intr.height)
        })
        .expect("an isolated neighbour in F1's left view");
    let m = &view.markers[k];
    let robot = m.robot;
    let colour = marker_colour(robot).map(|c| c as f64);

    // Fisher information from the coverage model.
    let x_cam = world.cameras[0].to_camera(&world.robots[robot].marker);
    let axis = x_cam.normalize();
    let sin_a = sc.marker().radius / x_cam.norm();
    let sigma = 2.0;
    let c_perp2 = colour.iter().map(|c| c * c).sum::<f64>() - colour.iter().sum::<f64>().powi(2) / 3.0;
    let h = 1e-4;
    let mut info = nalgebra::Matrix2::<f64>::zeros();
    let reach = m.semi_major_px + 3.0;
    for v in (m.ellipse_v - reach).floor() as i64..=(m.ellipse_v + reach).ceil() as i64 {
        for u in (m.ellipse_u - reach).floor() as i64..=(m.ellipse_u + reach).ceil() as i64 {
            let a = |du: f64, dv: f64| coverage_model(&intr, &axis, sin_a, u as f64 + du, v as f64 + dv);
            let g = nalgebra::Vector2::new(
                -(a(h, 0.0) - a(-h, 0.0)) / (2.0 * h),
                -(a(0.0, h) - a(0.0, -h)) / (2.0 * h),
            );
            info += g * g.transpose();
        }
    }
    let crb = (info * c_perp2 / (sigma * sigma)).try_inverse().unwrap();
    let (crb_u, crb_v) = (crb[(0, 0)].sqrt(), crb[(1, 1)].sqrt());

    // Scatter over noise seeds.
    let palette: Vec<[u8; 3]> = (0..sc.robot_count()).map(marker_colour).collect();
    let mut extractor = Extractor::new(ExtractorParams::default(), palette);
    let mut noise = stereoservo::vision::noise::ImageNoise::new();
    let (mut us, mut vs) = (Vec::new(), Vec::new());
    for seed in 0..300u64 {
        let mut img = clean.rgba.clone();
        let key = stereoservo::vision::noise::NoiseKey {
            seed,
            frame: 0,
            view: 0,
        };
        noise.apply(
            &mut img,
            stereoservo::vision::noise::Window::full(clean.width),
            sigma,
            0.0,
            key,
        );
        let blobs = extractor.extract(
            &ImageRgba {
                width: clean.width,
                height: clean.height,
                data: &img,
            },
            &intr,
        );
        let b = blobs.iter().find(|b| b.robot == robot).expect("found under noise");
        us.push(b.u);
        vs.push(b.v);
    }
    let std = |x: &[f64]| {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
    };
    let (su, sv) = (std(&us), std(&vs));
    println!(
        "{} (r = {:.2} px) under σ = {sigma}: std u {su:.5} px (CRB {crb_u:.5}, ratio {:.2}), std v {sv:.5} px (CRB {crb_v:.5}, ratio {:.2})",
        sc.robot_id(m.robot),
        m.truth_radius_px,
        su / crb_u,
        sv / crb_v
    );
    assert!(su <= 1.5 * crb_u && sv <= 1.5 * crb_v);
}
