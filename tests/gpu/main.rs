//! Pixels: the renderer against the pinhole model, the golden images, the
//! CPU and GPU extractors against the ground truth, pipelined frames, and
//! the closed loop through rendered frames. Every test needs a GPU adapter
//! (llvmpipe on a machine without one); under `CI=true` a missing adapter
//! fails instead of skipping.

#[path = "../common/mod.rs"]
mod common;

mod closed_loop_rendered;
mod extract;
mod golden;
mod gpu_moments;
mod lens;
mod pipelining;
mod render;
mod roi;
mod rolling;
mod stress;

use stereoservo::Scenario;
use stereoservo::vision::truth::{ViewTruth, stereo_truth};
use stereoservo::world::WorldSnapshot;

/// Every marker's ground truth in every view of `world` (F1 left, F1
/// right, …).
fn truth(sc: &Scenario, world: &WorldSnapshot) -> Vec<ViewTruth> {
    stereo_truth(
        sc.intrinsics(),
        None,
        sc.mount().baseline,
        sc.marker().radius,
        &world.cameras,
        &world.markers(),
    )
}

/// A renderer of every view of `sc` as the loop measures them (its
/// `measure_msaa`) and a CPU extractor of its palette.
/// `paper` with leader L1 swinging out of the views and back, its marker
/// moving tens of pixels between frames.
fn swinging_leader() -> Scenario {
    Scenario::paper()
        .with_set("leader.L1.amplitude", "[0.25, 0.0]")
        .and_then(|s| s.with_set("leader.L1.omega", "[1.5, 1.5]"))
        .unwrap()
}

fn measuring(
    ctx: &stereoservo::render::GpuContext,
    sc: &Scenario,
) -> (stereoservo::render::Renderer, stereoservo::vision::extract::Extractor) {
    use stereoservo::vision::extract::{Extractor, ExtractorParams};
    let intr = sc.intrinsics();
    let options = stereoservo::scenario::RenderOptions {
        msaa: sc.render().measure_msaa,
        ..*sc.render()
    };
    let views = 2 * sc.followers().len();
    let renderer = stereoservo::render::Renderer::new(ctx, intr.width, intr.height, views, &options).unwrap();
    let palette = stereoservo::render::scene::marker_palette(sc.robot_count());
    (renderer, Extractor::new(ExtractorParams::default(), palette))
}
