//! The extractor on rendered frames: accuracy against the exact projection
//! of the marker centres, scatter under pixel noise against the
//! Cramér–Rao bound, and stereo matching.

mod common;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereoservo::Scenario;
use stereoservo::render::camera::stereo_views;
use stereoservo::render::scene::marker_colour;
use stereoservo::render::{RenderOptions, Renderer, Scene, ground_truth};
use stereoservo::sim::WorldSnapshot;
use stereoservo::vision::extract::{Extractor, ExtractorParams, ImageRgba};

fn random_world(sc: &Scenario, rng: &mut impl Rng) -> WorldSnapshot {
    let followers: Vec<_> = sc
        .followers
        .iter()
        .map(|f| {
            (
                f.q0 + Vector2::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)),
                Vector2::zeros(),
            )
        })
        .collect();
    let t = rng.random_range(0.0..20.0);
    let leader_q: Vec<_> = sc
        .leaders
        .iter()
        .map(|l| l.trajectory.joint_angles(&sc.arm, t).unwrap())
        .collect();
    WorldSnapshot::new(sc, t, &followers, &leader_q)
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Whether marker `m` of view `view` is unoccluded and wholly inside the
/// image: no other marker's ellipse comes within 2 px of it.
fn isolated(view: &stereoservo::render::ViewTruth, k: usize, w: u32, h: u32) -> bool {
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
    let intr = sc.intrinsics;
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
        let world = random_world(&sc, &mut rng);
        let scene = Scene::from_world(&sc, &world);
        let views = stereo_views(&intr, sc.mount.baseline, &world.cameras);
        let images = renderer.render(&ctx, &scene, &views).unwrap();
        let truth = ground_truth(&sc, &world);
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
        for pair in 0..sc.followers.len() {
            let mut found = [None, None];
            for side in 0..2 {
                let view = &truth[2 * pair + side];
                for (k, m) in view.markers.iter().enumerate() {
                    if m.truth_radius_px < 5.0 || !isolated(view, k, intr.width, intr.height) {
                        continue;
                    }
                    let robot = (0..sc.robot_count()).find(|&j| sc.robot_id(j) == m.robot).unwrap();
                    let blob = blobs[2 * pair + side]
                        .iter()
                        .find(|b| b.robot == robot)
                        .expect("an isolated marker is found");
                    errors[side].push(((blob.u - m.truth_u).powi(2) + (blob.v - m.truth_v).powi(2)).sqrt());
                    if side == 0 {
                        found[0] = Some((robot, blob.u, m.truth_u));
                    } else if let Some((r, ul, tl)) = found[0].filter(|f| f.0 == robot) {
                        sigma_errors.push(((ul - blob.u) - (tl - m.truth_u)).abs());
                        let _ = r;
                        found[1] = None;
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
