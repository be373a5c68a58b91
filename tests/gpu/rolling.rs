//! The rolling shutter (`[camera] line_time_s`): a moving marker rendered
//! row by row against a supersampled reference of each row at its own
//! time, its shift from the global shutter's against the first-order
//! prediction u̇ ℓ (v_c − (H − 1)/2), and the analytic measurement's
//! centroid (`vision::rolling`) against the rendered one.

use nalgebra::{Matrix3, Vector3};
use stereoservo::model::kinematics::{CameraMotion, CameraPose};
use stereoservo::render::camera::pinhole_view;
use stereoservo::render::{Renderer, RollingView, Scene, ViewSpec};
use stereoservo::scenario::RenderOptions;
use stereoservo::vision::camera::{Intrinsics, sphere_image};
use stereoservo::vision::rolling::{MovingPoint, RollingShutter, rolling_centre};

use crate::common;
use crate::render::centroid;

const COLOUR: [u8; 3] = [255, 0, 0];

/// The silhouette of a sphere of radius `r` whose camera-frame centre
/// moves as `m`, each pixel row at its own read time, supersampled
/// 16 × 16 per pixel over `bbox` (u0, u1, v0, v1): its centroid.
fn supersampled(
    intr: &Intrinsics,
    shutter: Option<&RollingShutter>,
    m: &MovingPoint,
    r: f64,
    bbox: [i64; 4],
) -> [f64; 2] {
    const N: usize = 16;
    let (mut n, mut su, mut sv) = (0usize, 0.0, 0.0);
    for v in bbox[2]..=bbox[3] {
        let c = m.at(shutter.map_or(0.0, |s| s.row_time(v as f64)));
        let axis = c.normalize();
        let cos2_alpha = 1.0 - r * r / c.norm_squared();
        for u in bbox[0]..=bbox[1] {
            for i in 0..N {
                for j in 0..N {
                    let x = u as f64 - 0.5 + (i as f64 + 0.5) / N as f64;
                    let y = v as f64 - 0.5 + (j as f64 + 0.5) / N as f64;
                    let d = Vector3::new(x - intr.cx, y - intr.cy, intr.focal_px);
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
    [su / n as f64, sv / n as f64]
}

/// A camera standing still at the world origin, looking along +z (its
/// frame is the world's), as a global-shutter view and read by `shutter`.
fn still_camera(intr: &Intrinsics, shutter: RollingShutter) -> (ViewSpec, ViewSpec) {
    let pose = CameraPose {
        origin: Vector3::zeros(),
        cam_from_world: Matrix3::identity(),
    };
    let global = pinhole_view(intr, &pose);
    let rolling = ViewSpec {
        rolling: Some(RollingView {
            shutter,
            origin: pose.origin,
            motion: CameraMotion::default(),
        }),
        ..global
    };
    (global, rolling)
}

#[test]
fn a_moving_marker_read_row_by_row_is_centred_where_the_rows_saw_it() {
    let Some(ctx) = common::gpu() else { return };
    let intr = Intrinsics::centred(640, 640, 400.0);
    let shutter = RollingShutter::new(30e-6, intr.height).unwrap();
    let opts = RenderOptions {
        msaa: 1,
        ..RenderOptions::default()
    };
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, 2, &opts).unwrap();
    let (global, rolling) = still_camera(&intr, shutter);
    let r = 0.012;
    let cases = [
        // (centre, velocity): along u, along v, both, towards the camera,
        // near the top, bottom and centre rows.
        (Vector3::new(0.05, 0.2, 0.5), Vector3::new(0.3, 0.0, 0.0)),
        (Vector3::new(-0.1, -0.25, 0.6), Vector3::new(-0.4, 0.0, 0.0)),
        (Vector3::new(0.0, 0.22, 0.45), Vector3::new(0.0, 0.3, 0.0)),
        (Vector3::new(0.12, -0.18, 0.5), Vector3::new(0.25, -0.2, 0.0)),
        (Vector3::new(-0.05, 0.15, 0.4), Vector3::new(0.2, 0.1, -0.5)),
        (Vector3::new(0.08, 0.01, 0.5), Vector3::new(0.5, 0.0, 0.0)),
    ];
    let mut worst = [0.0f64; 3];
    for (x, x_dot) in cases {
        let m = MovingPoint { x, x_dot };
        let mut scene = Scene::default();
        scene.add_marker(&x, r, COLOUR);
        scene.spheres[0] = scene.spheres[0].moving(&x_dot, 0.0);
        let images = renderer.render(&ctx, &scene, &[global, rolling]).unwrap().to_vec();
        let still = sphere_image(&intr, &x, r).unwrap();
        let reach = 1.5 * still.semi_major + 6.0;
        let bbox = [
            (still.centre[0] - reach).floor() as i64,
            (still.centre[0] + reach).ceil() as i64,
            (still.centre[1] - reach).floor() as i64,
            (still.centre[1] + reach).ceil() as i64,
        ];
        let at_rest = centroid(&images[0], COLOUR, bbox).expect("the global view's marker");
        let rendered = centroid(&images[1], COLOUR, bbox).expect("the rolling view's marker");
        let reference = supersampled(&intr, Some(&shutter), &m, r, bbox);
        let (seen, _) = rolling_centre(&intr, None, &shutter, &m, r).unwrap();
        let analytic = sphere_image(&intr, &seen, r).unwrap().centre;
        // First order: the image velocity at the stamp times the centre
        // row's read time.
        let image_velocity = [
            intr.focal_px * (x_dot[0] * x[2] - x[0] * x_dot[2]) / (x[2] * x[2]),
            intr.focal_px * (x_dot[1] * x[2] - x[1] * x_dot[2]) / (x[2] * x[2]),
        ];
        let tau = shutter.row_time(at_rest[1]);
        let predicted = [image_velocity[0] * tau, image_velocity[1] * tau];
        let shift = [rendered[0] - at_rest[0], rendered[1] - at_rest[1]];
        let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let errors = [
            dist(rendered, reference),
            dist(rendered, analytic),
            dist(shift, predicted),
        ];
        println!(
            "centre row {:.1}, image velocity ({:.0}, {:.0}) px/s: shift ({:.3}, {:.3}) px, first order ({:.3}, {:.3}); \
             |rendered − supersampled| {:.4}, |rendered − analytic| {:.4} px",
            at_rest[1],
            image_velocity[0],
            image_velocity[1],
            shift[0],
            shift[1],
            predicted[0],
            predicted[1],
            errors[0],
            errors[1]
        );
        if tau.abs() > 3e-3 {
            assert!(dist(shift, [0.0; 2]) > 0.3, "the shutter shifts the marker: {shift:?}");
        }
        // First order in the readout: the second-order terms (the row's
        // speed changing the time, v̇ ℓ ≲ 0.01) leave a few per cent.
        assert!(
            errors[2] <= 0.03 * dist(predicted, [0.0; 2]) + 0.01,
            "shift {shift:?} against first order {predicted:?}"
        );
        for (w, e) in worst.iter_mut().zip(errors) {
            *w = w.max(e);
        }
    }
    println!(
        "worst: |rendered − supersampled| {:.4} px, |rendered − analytic| {:.4} px, |shift − first order| {:.4} px",
        worst[0], worst[1], worst[2]
    );
    assert!(worst[0] <= 0.02, "rendered vs supersampled: {} px", worst[0]);
    assert!(worst[1] <= 0.02, "rendered vs analytic: {} px", worst[1]);
}

#[test]
fn features_json_gives_the_rolling_shutter_centre_and_the_extractor_finds_it() {
    let Some(ctx) = common::gpu() else { return };
    let sc = stereoservo::Scenario::paper()
        .with_set("camera.line_time_s", "30e-6")
        .unwrap();
    // t = 3 s: the followers still converging, the leaders swinging.
    let world = stereoservo::sim::world_at(&sc, 3.0).unwrap();
    let intr = *sc.intrinsics();
    let opts = RenderOptions {
        msaa: sc.render().measure_msaa,
        ..*sc.render()
    };
    let (scene, specs) = stereoservo::render::stereo_frame(&sc, &world);
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, specs.len(), &opts).unwrap();
    let images = renderer.render(&ctx, &scene, &specs).unwrap().to_vec();
    let views = stereoservo::record::features::features(&sc, &world, &images);
    let (mut to_rolling, mut to_global, mut n) = (0.0f64, 0.0f64, 0usize);
    let mut worst = 0.0f64;
    for view in &views {
        for m in &view.markers {
            let [ru, rv] = m.truth_rolling.expect("a rolling shutter gives the rolling truth");
            let (Some(u), Some(v)) = (m.u, m.v) else { continue };
            let shift = ((ru - m.truth_u).powi(2) + (rv - m.truth_v).powi(2)).sqrt();
            if m.own || shift < 0.01 || m.area_px.unwrap() < 0.97 * std::f64::consts::PI * m.truth_radius_px.powi(2) {
                continue;
            }
            let e = ((u - ru).powi(2) + (v - rv).powi(2)).sqrt();
            to_rolling += e;
            to_global += ((u - m.truth_u).powi(2) + (v - m.truth_v).powi(2)).sqrt();
            worst = worst.max(e);
            n += 1;
        }
    }
    let (to_rolling, to_global) = (to_rolling / n as f64, to_global / n as f64);
    println!(
        "{n} whole moving markers: |extracted − truth_rolling| mean {to_rolling:.4} px (max {worst:.4}), \
         |extracted − truth (global)| mean {to_global:.4} px"
    );
    assert!(n >= 20, "too few moving markers: {n}");
    assert!(to_rolling <= 0.25 * to_global, "{to_rolling} vs {to_global}");
    assert!(worst <= 0.05, "{worst}");
    // And the global shutter gives none.
    let sc0 = stereoservo::Scenario::paper();
    let views0 = stereoservo::record::features::features(&sc0, &world, &images);
    assert!(
        views0
            .iter()
            .flat_map(|v| &v.markers)
            .all(|m| m.truth_rolling.is_none())
    );
}

/// The region-of-interest windows of a rolling-shutter view are drawn
/// only where its markers' reaches are (`rolling_marker_reach`, the quad
/// `vs_marker_rolling` draws): a fast-moving marker changes no pixel
/// outside its reach.
#[test]
fn a_moving_marker_read_row_by_row_changes_no_pixel_outside_its_reach() {
    use rand::{Rng, SeedableRng};
    use stereoservo::render::{MarkerReach, rolling_marker_reach};
    let Some(ctx) = common::gpu() else { return };
    let intr = Intrinsics::centred(640, 640, 400.0);
    let shutter = RollingShutter::new(60e-6, intr.height).unwrap();
    let (_, view) = still_camera(&intr, shutter);
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, 1, &RenderOptions::default()).unwrap();
    let background = renderer.render(&ctx, &Scene::default(), &[view]).unwrap()[0].clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
    let mut within = 0;
    for _ in 0..60 {
        let (x, y) = (rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9));
        let z: f64 = rng.random_range(0.15..1.2);
        let radius = rng.random_range(0.005..0.04);
        let centre = Vector3::new(x * z, y * z, z);
        // Up to 3 m/s: thousands of pixels a second near the camera.
        let velocity = Vector3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-1.0..1.0),
        );
        let mut scene = Scene::default();
        scene.add_marker(&centre, radius, COLOUR);
        scene.spheres[0] = scene.spheres[0].moving(&velocity, 0.0);
        let img = &renderer.render(&ctx, &scene, &[view]).unwrap()[0];
        let reach = rolling_marker_reach(
            &MovingPoint {
                x: centre,
                x_dot: velocity,
            },
            radius,
            &intr,
            &shutter,
        );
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
                        "the marker at {centre:?} moving at {velocity:?} changes ({u}, {v}) outside {b:?}"
                    ),
                    MarkerReach::Hidden => panic!("the marker at {centre:?}, called hidden, changes ({u}, {v})"),
                    MarkerReach::Unbounded => {}
                }
            }
        }
        within += (changed > 0 && matches!(reach, MarkerReach::Within(_))) as usize;
    }
    assert!(within >= 30, "markers drawn within a bounded reach: {within}");
}
