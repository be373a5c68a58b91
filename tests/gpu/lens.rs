//! Views through a lens (`wide_lens`: k1 = −0.28, k2 = 0.09, p1 = 0.0008,
//! p2 = −0.0005, f = 320 px): rendered markers against their exact
//! distorted silhouettes, the extractor's undistorted centres against the
//! pinhole truth, link outlines against the exact distorted outline, and
//! the closed loop through the lens with the right and a wrong assumed lens.

use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use stereoservo::Scenario;
use stereoservo::record::features::features;
use stereoservo::render::scene::marker_colour;
use stereoservo::render::{Renderer, Scene, stereo_frame};
use stereoservo::scenario::RenderOptions;
use stereoservo::vision::lens::undistort_pixel;

use crate::common;
use crate::render::{centroid, coverage};

fn wide_lens() -> Scenario {
    Scenario::from_builtin("wide_lens").unwrap()
}

/// The exact silhouette of a sphere (centre `c`, camera frame, radius `r`)
/// through the lens, supersampled 16 × 16 per pixel over `bbox` (u0, u1,
/// v0, v1 inclusive): its area (px²) and centroid.
fn exact_distorted_silhouette(sc: &Scenario, side: usize, c: &Vector3<f64>, r: f64, bbox: [i64; 4]) -> (f64, [f64; 2]) {
    let intr = sc.intrinsics();
    let lens = &sc.lens()[side];
    let axis = c.normalize();
    let cos2_alpha = 1.0 - r * r / c.norm_squared();
    const N: usize = 16;
    let (mut n, mut su, mut sv) = (0usize, 0.0, 0.0);
    for v in bbox[2]..=bbox[3] {
        for u in bbox[0]..=bbox[1] {
            for i in 0..N {
                for j in 0..N {
                    let x = u as f64 - 0.5 + (i as f64 + 0.5) / N as f64;
                    let y = v as f64 - 0.5 + (j as f64 + 0.5) / N as f64;
                    let [px, py] = undistort_pixel(intr, lens, x, y).unwrap();
                    let d = Vector3::new(px - intr.cx, py - intr.cy, intr.focal_px);
                    let ad = axis.dot(&d);
                    if ad > 0.0 && cos2_alpha * d.norm_squared() - ad * ad < 0.0 {
                        n += 1;
                        su += x;
                        sv += y;
                    }
                }
            }
        }
    }
    let per = (N * N) as f64;
    (n as f64 / per, [su / n.max(1) as f64, sv / n.max(1) as f64])
}

#[test]
fn rendered_markers_through_a_lens_are_centred_on_their_exact_distorted_silhouettes() {
    let Some(ctx) = common::gpu() else { return };
    let sc = wide_lens();
    let intr = *sc.intrinsics();
    let views = 2 * sc.followers().len();
    let opts = RenderOptions {
        msaa: 1,
        ..*sc.render()
    };
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, views, &opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let mut errors = Vec::new();
    for _ in 0..8 {
        let world = common::random_world(&sc, &mut rng, 0.25);
        let (scene, specs) = stereo_frame(&sc, &world);
        let images = renderer.render(&ctx, &scene, &specs).unwrap().to_vec();
        let truth = features(&sc, &world, &images);
        for (k, view) in truth.iter().enumerate() {
            let pose = world.cameras[k / 2].stereo_pair(sc.mount().baseline)[k % 2];
            for m in &view.markers {
                let Some([du, dv]) = m.truth_distorted else {
                    panic!("a lens gives distorted truth")
                };
                if m.truth_radius_px < 5.0 {
                    continue;
                }
                let reach = 1.3 * m.semi_major_px + 3.0;
                let bbox = [
                    (du - reach).floor() as i64,
                    (du + reach).ceil() as i64,
                    (dv - reach).floor() as i64,
                    (dv + reach).ceil() as i64,
                ];
                if bbox[0] < 0 || bbox[2] < 0 || bbox[1] >= intr.width as i64 || bbox[3] >= intr.height as i64 {
                    continue;
                }
                let colour = marker_colour(m.robot);
                let Some(rendered) = centroid(&images[k], colour, bbox) else {
                    continue;
                };
                let c = pose.to_camera(&world.robots[m.robot].marker);
                let (area, exact) = exact_distorted_silhouette(&sc, k % 2, &c, sc.marker().radius, bbox);
                // Occluded (a link in front) or clipped: not the whole silhouette.
                let rendered_area: f64 = (bbox[2]..=bbox[3])
                    .flat_map(|v| (bbox[0]..=bbox[1]).map(move |u| (u, v)))
                    .filter_map(|(u, v)| coverage(images[k].pixel(u as u32, v as u32), colour, 2.5))
                    .sum();
                if (rendered_area - area).abs() > 0.03 * area {
                    continue;
                }
                errors.push(((rendered[0] - exact[0]).powi(2) + (rendered[1] - exact[1]).powi(2)).sqrt());
            }
        }
    }
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    println!(
        "{} isolated markers through the lens: |rendered centroid − exact distorted silhouette's| mean {mean:.4} px, max {worst:.4} px",
        errors.len()
    );
    assert!(
        errors.len() >= 60,
        "too few isolated markers measured: {}",
        errors.len()
    );
    assert!(
        worst <= 0.05,
        "a marker is {worst} px off its distorted silhouette's centroid"
    );
}

#[test]
fn the_extractor_undistorts_to_the_pinhole_projection_over_200_states() {
    let Some(ctx) = common::gpu() else { return };
    let sc = wide_lens();
    let intr = *sc.intrinsics();
    let views = 2 * sc.followers().len();
    let opts = RenderOptions {
        msaa: sc.render().measure_msaa,
        ..*sc.render()
    };
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, views, &opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(160);
    let mut errors = Vec::new();
    for _ in 0..200 {
        let world = common::random_world(&sc, &mut rng, 0.25);
        let (scene, specs) = stereo_frame(&sc, &world);
        let images = renderer.render(&ctx, &scene, &specs).unwrap().to_vec();
        for view in features(&sc, &world, &images) {
            let near = |a: &stereoservo::vision::truth::MarkerTruth| {
                let [u, v] = a.truth_distorted.unwrap();
                view.markers.iter().any(|b| {
                    let [bu, bv] = b.truth_distorted.unwrap();
                    b.robot != a.robot && (u - bu).hypot(v - bv) < 1.5 * (a.semi_major_px + b.semi_major_px) + 6.0
                })
            };
            for m in &view.markers {
                let [du, dv] = m.truth_distorted.unwrap();
                let margin = 1.5 * m.semi_major_px + 4.0;
                let inside =
                    du > margin && dv > margin && du < intr.width as f64 - margin && dv < intr.height as f64 - margin;
                let (Some(u), Some(v), Some(area)) = (m.u, m.v, m.area_px) else {
                    continue;
                };
                let whole = (area / (std::f64::consts::PI * m.semi_major_px * m.semi_minor_px) - 1.0).abs() < 0.03;
                if m.truth_radius_px < 5.0 || !inside || !whole || near(m) {
                    continue;
                }
                errors.push((u - m.truth_u).hypot(v - m.truth_v));
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let p99 = errors[(errors.len() * 99) / 100];
    println!(
        "{} isolated markers through the lens: |(u, v) − pinhole truth| mean {mean:.4} px, p99 {p99:.4} px, max {:.4} px",
        errors.len(),
        errors.last().unwrap()
    );
    assert!(errors.len() >= 1000, "too few isolated markers: {}", errors.len());
    assert!(mean <= 0.05, "mean error {mean} px");
    assert!(p99 <= 0.2, "p99 error {p99} px");
}

/// The convex hull of points (Andrew's monotone chain), counter-clockwise.
fn hull(mut p: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| (a - o).perp(&(b - o));
    let mut h: Vec<Vector2<f64>> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let points: Vec<_> = if pass == 0 {
            p.clone()
        } else {
            p.iter().rev().cloned().collect()
        };
        for q in points {
            while h.len() >= start + 2 && cross(&h[h.len() - 2], &h[h.len() - 1], &q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

fn inside_hull(h: &[Vector2<f64>], q: &Vector2<f64>) -> bool {
    (0..h.len()).all(|k| (h[(k + 1) % h.len()] - h[k]).perp(&(q - h[k])) > 0.0)
}

#[test]
fn link_outlines_through_a_lens_lie_within_half_a_pixel_of_the_exact_distorted_outline() {
    let Some(ctx) = common::gpu() else { return };
    let sc = wide_lens();
    let intr = *sc.intrinsics();
    let lens = sc.lens()[0];
    let world = stereoservo::sim::world_at(&sc, 0.0).unwrap();
    let (full, specs) = stereo_frame(&sc, &world);
    let pose = world.cameras[0];
    let opts = RenderOptions {
        msaa: 1,
        ..*sc.render()
    };
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, 1, &opts).unwrap();
    // The scene's links, and two long ones placed along the image's left
    // and top edges, where the lens bends lines most: 0.8 m at 0.4 m depth,
    // their pinhole images reaching past the image (a box along camera y,
    // resp. x; the second axis is negated so the box is not mirrored).
    let rt = pose.cam_from_world.transpose();
    let edge_link = |along: Vector3<f64>, across: Vector3<f64>, at: Vector3<f64>| {
        let mut link = full.cubes[0];
        let cols = [rt * along, rt * across, rt * Vector3::new(0.0, 0.0, 0.03)];
        for (c, col) in cols.iter().enumerate() {
            link.model[c] = [col[0] as f32, col[1] as f32, col[2] as f32, 0.0];
        }
        let t = pose.origin + rt * at;
        link.model[3] = [t[0] as f32, t[1] as f32, t[2] as f32, 1.0];
        link
    };
    let mut links = full.cubes.clone();
    links.push(edge_link(
        Vector3::new(0.0, 0.8, 0.0),
        Vector3::new(-0.03, 0.0, 0.0),
        Vector3::new(-0.44, 0.0, 0.4),
    ));
    links.push(edge_link(
        Vector3::new(0.8, 0.0, 0.0),
        Vector3::new(0.0, 0.03, 0.0),
        Vector3::new(0.0, -0.44, 0.4),
    ));
    let (mut checked, mut near_edge, mut worst_links) = (0usize, 0usize, 0usize);
    for link in &links {
        let m = link.model;
        let corners: Vec<Vector3<f64>> = (0..8)
            .map(|c| {
                let p = [0, 1, 2].map(|k| if (c >> k) & 1 == 1 { 0.5 } else { -0.5 });
                let w = Vector3::from_fn(|r, _| (0..3).map(|k| m[k][r] as f64 * p[k]).sum::<f64>() + m[3][r] as f64);
                pose.to_camera(&w)
            })
            .collect();
        if corners.iter().any(|c| c[2] < 0.05) {
            continue;
        }
        let outline = hull(corners.iter().map(|c| Vector2::from(intr.project(c))).collect());
        let inside = |u: f64, v: f64| {
            let [x, y] = undistort_pixel(&intr, &lens, u, v).unwrap();
            inside_hull(&outline, &Vector2::new(x, y))
        };
        let scene = Scene {
            cubes: vec![*link],
            ..Scene::default()
        };
        let img = renderer.render(&ctx, &scene, &specs[..1]).unwrap()[0].clone();
        // The outline's box in the image (the hull's edges through the lens).
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for k in 0..outline.len() {
            let (a, c) = (outline[k], outline[(k + 1) % outline.len()]);
            for s in 0..=64 {
                let p = a + (c - a) * (s as f64 / 64.0);
                let [u, v] = stereoservo::vision::lens::distort_pixel(&intr, &lens, p.x, p.y);
                b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
            }
        }
        let clamp = |x: f64, n: u32| x.clamp(0.0, n as f64 - 1.0) as u32;
        let (u0, v0) = (clamp(b[0] - 3.0, intr.width), clamp(b[1] - 3.0, intr.height));
        let (u1, v1) = (clamp(b[2] + 3.0, intr.width), clamp(b[3] + 3.0, intr.height));
        let at = |u: u32, v: u32| inside(u as f64, v as f64);
        let mut wrong = 0usize;
        for v in v0..=v1 {
            for u in u0..=u1 {
                let centre = at(u, v);
                let next_to_outline = (v.saturating_sub(1)..=(v + 1).min(intr.height - 1))
                    .any(|y| (u.saturating_sub(1)..=(u + 1).min(intr.width - 1)).any(|x| at(x, y) != centre));
                let expect = if next_to_outline {
                    // Decided only where a half-pixel ring around the centre
                    // lies on one side of the exact outline.
                    let ring: Vec<bool> = (0..16)
                        .map(|k| {
                            let t = std::f64::consts::TAU * k as f64 / 16.0;
                            inside(u as f64 + 0.5 * t.cos(), v as f64 + 0.5 * t.sin())
                        })
                        .collect();
                    if ring.iter().any(|&r| r != centre) {
                        continue;
                    }
                    checked += 1;
                    if u < 64 || v < 64 || u >= intr.width - 64 || v >= intr.height - 64 {
                        near_edge += 1;
                    }
                    centre
                } else {
                    centre
                };
                let drawn = img.pixel(u, v)[0] != 10;
                if drawn != expect {
                    wrong += 1;
                }
            }
        }
        worst_links += usize::from(wrong > 0);
        assert_eq!(
            wrong, 0,
            "a link's rendered outline strays more than 0.5 px from the exact one ({wrong} px)"
        );
    }
    println!(
        "link outlines through the lens: {checked} pixels next to an outline (0.5–1.5 px off it) checked, {near_edge} of them near the image edge"
    );
    assert_eq!(worst_links, 0);
    assert!(
        near_edge >= 200,
        "too few outline pixels near the image edge: {near_edge}"
    );
}

#[test]
fn wide_lens_through_pixels_is_contained_within_2_mm_with_the_right_lens() {
    let Some(_ctx) = common::gpu() else { return };
    for (id, err, in_hull) in common::run_containment(&["--scenario", "wide_lens"]) {
        println!("{id}: containment {:.3} mm through the wide lens", err * 1e3);
        assert!(in_hull, "{id} ends outside the hull");
        assert!(err <= 2e-3, "{id}: {err} m");
    }
}
