use std::time::Instant;
use stereoservo::Scenario;
use stereoservo::render::camera::stereo_views;
use stereoservo::render::scene::marker_colour;
use stereoservo::render::{GpuContext, Renderer, Scene};
use stereoservo::vision::extract::{Extractor, ExtractorParams, ImageRgba};
fn main() {
    let ctx = GpuContext::new().unwrap();
    let sc = Scenario::paper();
    let world = stereoservo::sim::world_at(&sc, 5.0).unwrap();
    let scene = Scene::from_world(&sc, &world);
    let views = stereo_views(&sc.intrinsics, sc.mount.baseline, &world.cameras);
    let mut r = Renderer::new(&ctx, 640, 640, 8, &sc.render).unwrap();
    let images = r.render(&ctx, &scene, &views).unwrap().to_vec();
    let mut ex = Extractor::new(ExtractorParams::default(), (0..7).map(marker_colour).collect());
    let t = Instant::now();
    let mut n = 0;
    for _ in 0..50 {
        for img in &images {
            n += ex
                .extract(
                    &ImageRgba {
                        width: 640,
                        height: 640,
                        data: &img.rgba,
                    },
                    &sc.intrinsics,
                )
                .len();
        }
    }
    println!(
        "extract: {:.3} ms/view ({n} blobs)",
        t.elapsed().as_secs_f64() / 400.0 * 1e3
    );
    let t = Instant::now();
    for _ in 0..20 {
        r.render(&ctx, &scene, &views).unwrap();
    }
    println!("render: {:.3} ms/frame", t.elapsed().as_secs_f64() / 20.0 * 1e3);
}
