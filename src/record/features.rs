//! features.json of `render`: per follower and camera, every marker in
//! the image with its ground truth (`vision::truth`) beside what the
//! extractor found in the rendered view.

use std::path::Path;

use serde_json::{Value, json};

use super::write_atomic;
use crate::error::Result;
use crate::render::scene::marker_palette;
use crate::scenario::Scenario;
use crate::sim::AdapterInfo;
use crate::vision::extract::{Extractor, ExtractorParams};
use crate::vision::image::Image;
use crate::vision::truth::{ViewTruth, add_extracted, stereo_truth};
use crate::world::WorldSnapshot;

/// Every follower's views of `world` (F1 left, F1 right, …) with the
/// ground truth of each marker and the extractor's finds in `images`.
pub fn features(scenario: &Scenario, world: &WorldSnapshot, images: &[Image]) -> Vec<ViewTruth> {
    let intr = scenario.intrinsics();
    let mut truth = stereo_truth(
        intr,
        scenario.mount().baseline,
        scenario.marker().radius,
        &world.cameras,
        &world.markers(),
    );
    let mut extractor = Extractor::new(ExtractorParams::default(), marker_palette(scenario.robot_count()));
    let blobs: Vec<_> = images.iter().map(|img| extractor.extract(&img.view(), intr)).collect();
    add_extracted(&mut truth, &blobs);
    truth
}

/// The views as features.json lists them, robots by their ids.
fn views_json(scenario: &Scenario, views: &[ViewTruth]) -> Value {
    let views: Vec<Value> = views
        .iter()
        .map(|view| {
            let markers: Vec<Value> = view
                .markers
                .iter()
                .map(|m| {
                    json!({
                        "robot": scenario.robot_id(m.robot),
                        "own": m.own,
                        "truth_u": m.truth_u,
                        "truth_v": m.truth_v,
                        "truth_radius_px": m.truth_radius_px,
                        "ellipse_u": m.ellipse_u,
                        "ellipse_v": m.ellipse_v,
                        "semi_major_px": m.semi_major_px,
                        "semi_minor_px": m.semi_minor_px,
                        "u": m.u,
                        "v": m.v,
                        "area_px": m.area_px,
                    })
                })
                .collect();
            json!({
                "follower": scenario.followers()[view.follower].id,
                "camera": view.side.name(),
                "markers": markers,
            })
        })
        .collect();
    Value::Array(views)
}

/// Writes features.json for the frame of `world` at time `t`.
pub fn write_features(
    path: &Path,
    scenario: &Scenario,
    world: &WorldSnapshot,
    t: f64,
    adapter: &AdapterInfo,
    images: &[Image],
) -> Result<()> {
    let views = features(scenario, world, images);
    let doc = json!({
        "scenario": scenario.name(),
        "t": t,
        "adapter": adapter,
        "width": scenario.intrinsics().width,
        "height": scenario.intrinsics().height,
        "views": views_json(scenario, &views),
    });
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &doc)?;
        writeln!(w)
    })
}
