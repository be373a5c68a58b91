//! Rendering throughput: the `paper` scene's 8 stereo views (640 × 640)
//! per submission, readback included, at 4× MSAA and without.
//! `cargo bench --bench render`

use std::time::Instant;

use stereoservo::Scenario;
use stereoservo::render::camera::stereo_views;
use stereoservo::render::{GpuContext, Renderer, Scene};
use stereoservo::rendered::adapter_info;
use stereoservo::scenario::RenderOptions;

fn main() {
    let ctx = match GpuContext::new() {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("no GPU adapter, nothing to measure: {e}");
            std::process::exit(1);
        }
    };
    let info = adapter_info(&ctx);
    println!("adapter: {} ({})", info.name, info.backend);
    let sc = Scenario::paper();
    let world = stereoservo::sim::world_at(&sc, 5.0).expect("paper runs");
    let scene = Scene::from_world(&sc, &world);
    let views = stereo_views(sc.intrinsics(), sc.mount().baseline, &world.cameras);
    for msaa in [4, 1] {
        let opts = RenderOptions {
            msaa,
            ..RenderOptions::default()
        };
        let intr = sc.intrinsics();
        let mut r = Renderer::new(&ctx, intr.width, intr.height, views.len(), &opts).expect("renderer");
        for _ in 0..5 {
            r.render(&ctx, &scene, &views).expect("warm-up frame");
        }
        let frames = 100;
        let start = Instant::now();
        for _ in 0..frames {
            r.render(&ctx, &scene, &views).expect("frame");
        }
        let s = start.elapsed().as_secs_f64();
        let per_view = s / (frames * views.len()) as f64;
        println!(
            "MSAA ×{msaa}: {:.0} views/s ({:.3} ms per 640×640 view, {} views per submit, readback included)",
            1.0 / per_view,
            per_view * 1e3,
            views.len()
        );
    }
}
