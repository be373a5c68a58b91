//! The renderer against the pinhole model: rendered markers land where the
//! model says, rows agree between the rectified cameras, occlusion works,
//! bad render requests are refused.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use stereoservo::Scenario;
use stereoservo::render::camera::{
    FAR_PLANE, pinhole_projection, pinhole_view, project_through, stereo_views, view_matrix,
};
use stereoservo::render::scene::marker_colour;
use stereoservo::render::{Renderer, Scene};
use stereoservo::scenario::RenderOptions;
use stereoservo::vision::image::Image;

use crate::common;

/// Coverage α of `colour` in a pixel that holds that colour plus any grey
/// (background, links, posts are all grey): p = α c + γ (1, 1, 1), solved
/// by least squares; `None` if the residual shows another colour.
pub(crate) fn coverage(pixel: [u8; 4], colour: [u8; 3], tol: f64) -> Option<f64> {
    let p = [pixel[0] as f64, pixel[1] as f64, pixel[2] as f64];
    let c = colour.map(|v| v as f64);
    let (cc, c1, p_c, p_1) = (
        c.iter().map(|v| v * v).sum::<f64>(),
        c.iter().sum::<f64>(),
        (0..3).map(|k| c[k] * p[k]).sum::<f64>(),
        p.iter().sum::<f64>(),
    );
    let det = cc * 3.0 - c1 * c1;
    let alpha = (3.0 * p_c - c1 * p_1) / det;
    let gamma = (cc * p_1 - c1 * p_c) / det;
    // A negative α is the complement of the colour (yellow against blue:
    // yellow + blue is grey): another marker, not grey.
    let fits = alpha >= -0.02 && (0..3).all(|k| (p[k] - alpha * c[k] - gamma).abs() <= tol);
    fits.then_some(alpha.clamp(0.0, 1.0))
}

/// Coverage-weighted centroid of an isolated marker inside `bbox`, or
/// `None` if any pixel there holds something else.
pub(crate) fn centroid(img: &Image, colour: [u8; 3], bbox: [i64; 4]) -> Option<[f64; 2]> {
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    for v in bbox[2]..=bbox[3] {
        for u in bbox[0]..=bbox[1] {
            let a = coverage(img.pixel(u as u32, v as u32), colour, 2.5)?;
            sw += a;
            su += a * u as f64;
            sv += a * v as f64;
        }
    }
    (sw > 0.0).then(|| [su / sw, sv / sw])
}

#[test]
fn projection_matrix_reproduces_the_model_pinhole() {
    let sc = Scenario::paper();
    let world = stereoservo::sim::world_at(&sc, 0.0).unwrap();
    let intr = sc.intrinsics();
    let proj = pinhole_projection(intr, FAR_PLANE);
    for (i, cam) in world.cameras.iter().enumerate() {
        for r in &world.robots {
            let x = cam.to_camera(&r.marker);
            if x[2] <= intr.near {
                continue;
            }
            let uv = project_through(&(proj * view_matrix(cam)), intr.width, intr.height, &r.marker);
            let u = intr.cx + intr.focal_px * x[0] / x[2];
            let v = intr.cy + intr.focal_px * x[1] / x[2];
            assert!(
                (uv[0] - u).abs() < 1e-9 && (uv[1] - v).abs() < 1e-9,
                "follower {i}: {uv:?} vs ({u}, {v})"
            );
        }
    }
}

#[test]
fn rendered_markers_are_centred_on_the_projected_ellipse_in_both_cameras() {
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    let intr = *sc.intrinsics();
    let mut renderer = Renderer::new(
        &ctx,
        intr.width,
        intr.height,
        2 * sc.followers().len(),
        &RenderOptions::default(),
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut errors, mut row_gaps) = (Vec::new(), Vec::new());
    for _ in 0..12 {
        let world = common::random_world(&sc, &mut rng, 0.25);
        let scene = Scene::from_world(&sc, &world);
        let views = stereo_views(&intr, sc.mount().baseline, &world.cameras);
        let images = renderer.render(&ctx, &scene, &views).unwrap();
        let truth = crate::truth(&sc, &world);
        for pair in 0..sc.followers().len() {
            let mut rows = [Vec::new(), Vec::new()];
            for side in 0..2 {
                let view = &truth[2 * pair + side];
                for m in &view.markers {
                    if m.truth_radius_px < 5.0 {
                        continue;
                    }
                    let reach = m.semi_major_px + 2.0;
                    let bbox = [
                        (m.ellipse_u - reach).floor() as i64,
                        (m.ellipse_u + reach).ceil() as i64,
                        (m.ellipse_v - reach).floor() as i64,
                        (m.ellipse_v + reach).ceil() as i64,
                    ];
                    if bbox[0] < 0 || bbox[2] < 0 || bbox[1] >= intr.width as i64 || bbox[3] >= intr.height as i64 {
                        continue;
                    }
                    if let Some(c) = centroid(&images[2 * pair + side], marker_colour(m.robot), bbox) {
                        let err = ((c[0] - m.ellipse_u).powi(2) + (c[1] - m.ellipse_v).powi(2)).sqrt();
                        if err > 0.2 {
                            println!(
                                "view {} {} marker {} own {} r {:.2} ellipse ({:.2},{:.2}) centroid ({:.2},{:.2})",
                                pair, side, m.robot, m.own, m.truth_radius_px, m.ellipse_u, m.ellipse_v, c[0], c[1]
                            );
                        }
                        errors.push(err);
                        rows[side].push((m.robot, c[1], m.ellipse_v));
                    }
                }
            }
            for (robot, v_left, truth_left) in &rows[0] {
                if let Some((_, v_right, truth_right)) = rows[1].iter().find(|(r, _, _)| r == robot) {
                    // The ellipse centres' rows differ by a hair between the
                    // cameras (the sphere bias depends on the view angle):
                    // compare the measured gap with the true one.
                    row_gaps.push(((v_left - v_right) - (truth_left - truth_right)).abs());
                }
            }
        }
    }
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let worst_row = row_gaps.iter().cloned().fold(0.0, f64::max);
    println!(
        "{} isolated markers: |centroid − ellipse centre| mean {mean:.4} px, max {worst:.4} px; {} stereo pairs: max row gap {worst_row:.4} px",
        errors.len(),
        row_gaps.len()
    );
    assert!(
        errors.len() >= 100,
        "too few isolated markers measured: {}",
        errors.len()
    );
    assert!(worst <= 0.1, "a rendered marker is {worst} px off its ellipse centre");
    assert!(worst_row <= 0.05, "left and right rows differ by {worst_row} px");
}

#[test]
fn a_marker_behind_another_on_the_same_line_of_sight_is_hidden() {
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    let world = stereoservo::sim::world_at(&sc, 0.0).unwrap();
    let cam = world.cameras[0];
    let ray = (cam.cam_from_world.transpose() * Vector3::new(-0.05, 0.03, 1.0)).normalize();
    let (front_c, back_c) = ([255, 0, 0], [0, 0, 255]);
    let mut scene = Scene::default();
    scene.add_marker(&(cam.origin + 0.5 * ray), 0.008, back_c);
    scene.add_marker(&(cam.origin + 0.3 * ray), 0.008, front_c);
    let view = pinhole_view(sc.intrinsics(), &cam);
    let mut renderer = Renderer::new(&ctx, 640, 640, 1, &RenderOptions::default()).unwrap();
    let img = &renderer.render(&ctx, &scene, &[view]).unwrap()[0];
    let (mut front, mut back) = (0usize, 0usize);
    for px in img.rgba.chunks_exact(4) {
        if px[2] > 30 {
            back += 1;
        }
        if px[0] > 30 {
            front += 1;
        }
    }
    assert_eq!(back, 0, "the hidden marker shows {back} pixels");
    // The front one is a disc of radius ≈ f r / 0.3 = 10.7 px.
    let expected = std::f64::consts::PI * (400.0 * 0.008 / 0.3f64).powi(2);
    assert!(
        (front as f64 - expected).abs() < 0.1 * expected,
        "{front} px vs ≈{expected:.0}"
    );
}

#[test]
fn unsupported_render_requests_are_input_errors() {
    let Some(ctx) = common::gpu() else { return };
    let max = ctx.device.limits().max_texture_dimension_2d;
    for (w, h) in [(0, 640), (640, 0), (max + 1, 640)] {
        let err = Renderer::new(&ctx, w, h, 2, &RenderOptions::default())
            .err()
            .expect("refused");
        assert_eq!(err.exit_code(), 2, "{err}");
        assert!(err.to_string().contains("image size"), "{err}");
    }
    let flags = ctx
        .adapter
        .get_texture_format_features(stereoservo::render::COLOUR_FORMAT)
        .flags;
    for msaa in [3, 8, 16] {
        if msaa != 3 && flags.sample_count_supported(msaa) {
            continue;
        }
        let opts = RenderOptions {
            msaa,
            ..RenderOptions::default()
        };
        let err = Renderer::new(&ctx, 64, 64, 1, &opts).err().expect("refused");
        assert_eq!(err.exit_code(), 2, "{err}");
        assert!(err.to_string().contains(&format!("MSAA ×{msaa}")), "{err}");
    }
}

/// `render::marker_reach` is what lets a whole view be rendered as windows
/// around its markers: every pixel a marker's impostor changes must have
/// its centre in the box it gives, and a marker it calls hidden must
/// change none. Markers of random size all around a camera: in view, past
/// the image's edges, close enough to fill much of it, off to the side at
/// steep angles, beside and behind the camera; with one sample per pixel
/// (as measured) and four.
#[test]
fn a_marker_changes_no_pixel_outside_its_reach() {
    use rand::Rng;
    use stereoservo::model::kinematics::CameraPose;
    use stereoservo::render::{MarkerReach, marker_reach};
    let Some(ctx) = common::gpu() else { return };
    let sc = Scenario::paper();
    let intr = *sc.intrinsics();
    let cam = CameraPose {
        origin: Vector3::zeros(),
        cam_from_world: nalgebra::Matrix3::identity(),
    };
    let view = pinhole_view(&intr, &cam);
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let (mut within, mut past_edge, mut hidden, mut unbounded, mut widest) = (0, 0, 0, 0, 0.0f64);
    for msaa in [1, 4] {
        let options = RenderOptions {
            msaa,
            ..RenderOptions::default()
        };
        let mut renderer = Renderer::new(&ctx, intr.width, intr.height, 1, &options).unwrap();
        let background = renderer.render(&ctx, &Scene::default(), &[view]).unwrap()[0].clone();
        for _ in 0..120 {
            // Normalised image position up to twice the image's half-width
            // out, at depths from behind the camera to 1.5 m.
            let (x, y) = (rng.random_range(-1.6..1.6), rng.random_range(-1.6..1.6));
            let z: f64 = rng.random_range(-0.05..1.5);
            let radius = rng.random_range(0.005..0.04);
            let centre = Vector3::new(x * z.abs().max(0.02), y * z.abs().max(0.02), z);
            let mut scene = Scene::default();
            scene.add_marker(&centre, radius, marker_colour(0));
            let img = &renderer.render(&ctx, &scene, &[view]).unwrap()[0];
            let reach = marker_reach(&centre, radius, &intr);
            let mut changed = 0;
            for v in 0..intr.height {
                for u in 0..intr.width {
                    if img.pixel(u, v) == background.pixel(u, v) {
                        continue;
                    }
                    changed += 1;
                    match reach {
                        MarkerReach::Within(b) => assert!(
                            b[0] <= u as f64 && u as f64 <= b[2] && b[1] <= v as f64 && v as f64 <= b[3],
                            "msaa {msaa}: the marker at {centre:?} (r {radius}) changes pixel ({u}, {v}) outside {b:?}"
                        ),
                        MarkerReach::Hidden => {
                            panic!(
                                "msaa {msaa}: the marker at {centre:?} (r {radius}), called hidden, changes ({u}, {v})"
                            )
                        }
                        MarkerReach::Unbounded => {}
                    }
                }
            }
            match reach {
                MarkerReach::Within(b) if changed > 0 => {
                    within += 1;
                    widest = widest.max(b[2] - b[0]);
                    past_edge +=
                        (b[0] < 0.0 || b[1] < 0.0 || b[2] > intr.width as f64 || b[3] > intr.height as f64) as usize;
                }
                MarkerReach::Within(_) => {}
                MarkerReach::Hidden => hidden += 1,
                MarkerReach::Unbounded => unbounded += 1,
            }
        }
    }
    println!(
        "{within} markers drawn within their reach ({past_edge} past the image's edge, widest {widest:.0} px), {hidden} hidden, {unbounded} unbounded"
    );
    assert!(within >= 60 && past_edge >= 10 && hidden >= 5, "the cases were met");
    assert!(widest > 100.0, "a marker close to the camera was drawn");
}

/// Windows drawn to each fidelity hold the whole view's pixels: all of
/// them (`EveryPixel`), or all but grey ones, which may be another grey
/// (`Markers`: an arm outside every marker's reach is left out), over runs
/// of frames drawn as windows one after the other, so that what each
/// frame leaves outside its windows (markers drawn whole, windows the
/// next frame does not have) meets the next frame's windows; at 1 sample
/// per pixel (a target per view) and 4 (one target for all views).
#[test]
fn windows_hold_the_whole_views_pixels_to_their_fidelity() {
    use rand::Rng;
    use stereoservo::render::{WindowFidelity, stereo_frame};
    use stereoservo::rendered::marker_windows;
    use stereoservo::vision::image::{Rect, ViewWindows, merge_touching};
    let Some(ctx) = common::gpu() else { return };
    let sc = crate::swinging_leader();
    let intr = *sc.intrinsics();
    let views = 2 * sc.followers().len();
    let grey = |p: &[u8]| p[0] == p[1] && p[1] == p[2];
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    for msaa in [1, 4] {
        let options = RenderOptions {
            msaa,
            ..RenderOptions::default()
        };
        for fidelity in [WindowFidelity::EveryPixel, WindowFidelity::Markers] {
            let mut whole = Renderer::new(&ctx, intr.width, intr.height, views, &options).unwrap();
            let mut windowed = Renderer::new(&ctx, intr.width, intr.height, views, &options).unwrap();
            let (mut coloured, mut greyed) = (0u64, 0u64);
            for k in 0..8 {
                let world = stereoservo::sim::world_at(&sc, 0.2 + 0.13 * k as f64).unwrap();
                let (scene, specs) = stereo_frame(&sc, &world);
                let reference = whole.render(&ctx, &scene, &specs).unwrap().to_vec();
                // Around every marker, grown by up to 40 px (a tracked
                // window's margin), and one window anywhere.
                let windows: Vec<Vec<Rect>> = (0..views)
                    .map(|v| {
                        let mut rects = marker_windows(&sc, &world, v).unwrap_or_default();
                        for r in &mut rects {
                            let grow = rng.random_range(0..40);
                            let (x, y) = (r.x.saturating_sub(grow), r.y.saturating_sub(grow));
                            *r = Rect {
                                x,
                                y,
                                width: (r.right() + grow).min(intr.width) - x,
                                height: (r.bottom() + grow).min(intr.height) - y,
                            };
                        }
                        let (x, y) = (rng.random_range(0..560), rng.random_range(0..560));
                        rects.push(Rect {
                            x,
                            y,
                            width: rng.random_range(8..80),
                            height: rng.random_range(8..80),
                        });
                        merge_touching(rects)
                    })
                    .collect();
                windowed.draw_windows(&ctx, &scene, &specs, &windows, fidelity).unwrap();
                windowed.start_readback(&ctx, views);
                let got: Vec<ViewWindows> = windowed
                    .finish_window_readback(&ctx, |rendered| rendered.iter().map(ViewWindows::of).collect())
                    .unwrap();
                for (v, (view, reference)) in got.iter().zip(&reference).enumerate() {
                    for (rect, data) in &view.windows {
                        for (i, p) in data.chunks_exact(4).enumerate() {
                            let (u, y) = (rect.x + i as u32 % rect.width, rect.y + i as u32 / rect.width);
                            let want = reference.pixel(u, y);
                            if p == want {
                                coloured += !grey(p) as u64;
                                continue;
                            }
                            assert!(
                                fidelity == WindowFidelity::Markers && grey(p) && grey(&want),
                                "msaa {msaa}, {fidelity:?}, frame {k}, view {v}: pixel ({u}, {y}) is {p:?}, the whole view's {want:?}"
                            );
                            greyed += 1;
                        }
                    }
                }
            }
            println!(
                "msaa {msaa}, {fidelity:?}: {coloured} coloured pixels as in the whole views, {greyed} grey ones of another grey"
            );
            assert!(coloured > 2000, "the windows held markers");
            assert_eq!(
                greyed > 0,
                fidelity == WindowFidelity::Markers,
                "arms are left out only to Markers"
            );
        }
    }
}
