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
use crate::vision::image::{Image, ViewRgba};
use crate::vision::truth::{ViewTruth, add_extracted, add_rolling, stereo_truth};
use crate::vision::undistort::rig_maps;
use crate::world::WorldSnapshot;

/// Every follower's views of `world` (F1 left, F1 right, …) with the
/// ground truth of each marker and the extractor's finds in `images`.
pub fn features(scenario: &Scenario, world: &WorldSnapshot, images: &[Image]) -> Vec<ViewTruth> {
    let intr = scenario.intrinsics();
    let rig = scenario.rig_calibration();
    let maps = rig_maps(&rig);
    let mut truth = stereo_truth(
        intr,
        maps.is_some().then_some(&rig.lens),
        scenario.mount().baseline,
        scenario.marker().radius,
        &world.cameras,
        &world.markers(),
    );
    if let Some(shutter) = scenario.rolling_shutter() {
        add_rolling(
            &mut truth,
            intr,
            maps.is_some().then_some(&rig.lens),
            shutter,
            scenario.marker().radius,
            |view, robot| world.moving_marker(scenario, view / 2, view % 2, robot),
        );
    }
    let mut extractor = Extractor::new(ExtractorParams::default(), marker_palette(scenario.robot_count()));
    let blobs: Vec<_> = images
        .iter()
        .enumerate()
        .map(|(k, img)| match &maps {
            Some(maps) => {
                let img = img.view();
                let view = ViewRgba::whole(&img);
                extractor
                    .extract_view_through(&view, &rig.assumed, Some(&maps[k % 2]))
                    .blobs
            }
            None => extractor.extract(&img.view(), intr),
        })
        .collect();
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
                    let mut marker = json!({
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
                    });
                    if let Some([u, v]) = m.truth_rolling {
                        marker["truth_rolling_u"] = json!(u);
                        marker["truth_rolling_v"] = json!(v);
                    }
                    if let Some([u, v]) = m.truth_distorted {
                        marker["truth_distorted_u"] = json!(u);
                        marker["truth_distorted_v"] = json!(v);
                        marker["distorted_u"] = json!(m.distorted.map(|d| d[0]));
                        marker["distorted_v"] = json!(m.distorted.map(|d| d[1]));
                    }
                    marker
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
    let doc = features_document(scenario, world, t, adapter, images);
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &doc)?;
        writeln!(w)
    })
}

/// features.json's content for the frame of `world` at time `t`.
pub fn features_document(
    scenario: &Scenario,
    world: &WorldSnapshot,
    t: f64,
    adapter: &AdapterInfo,
    images: &[Image],
) -> Value {
    let views = features(scenario, world, images);
    json!({
        "scenario": scenario.name(),
        "t": t,
        "adapter": adapter,
        "width": scenario.intrinsics().width,
        "height": scenario.intrinsics().height,
        "views": views_json(scenario, &views),
    })
}
