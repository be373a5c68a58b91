//! Measurement through pixels: render every follower's stereo pair (one
//! submission), apply the sensor's effects on the images, extract the
//! marker blobs, match them into (x1, x2, y). This layer joins the loop's
//! [`Measurement`] trait to the renderer; neither of them names the other.
//!
//! [`Rendered`] takes a frame through its parts, a file each: `pipeline`
//! (the renderer and the frames in flight on it), `roi` (which windows of
//! each view a frame renders), `sensor` (image noise and motion blur),
//! `extraction` (the blobs, from the GPU moments or the CPU extractors)
//! and `matching` (stereo matching, with the true cause of every loss).

use std::sync::Arc;

use crate::error::Result;
use crate::render::{GpuContext, Renderer, WindowFidelity};
use crate::scenario::{RenderOptions, Scenario};
use crate::sim::{AdapterInfo, Measured, Measurement, RoiCounts};
use crate::vision::extract::{Blob, Extracted};
use crate::vision::image::{Image, ViewRgba, copy_whole_views};
use crate::world::WorldSnapshot;
use extraction::BlobExtraction;
use matching::StereoMatching;
use pipeline::{FramePipeline, InFlight, Stage};
use roi::{Coverage, Plan, RoiTracker};
pub use roi::{marker_windows, still_windows};
use sensor::SensorEffects;

mod extraction;
mod matching;
mod pipeline;
mod roi;
mod sensor;

/// How much of its windows the loop renders exactly: where the pixels are
/// measured as rendered (no image noise, no motion blur), only what the
/// markers cover matters to the extractor; noise makes every pixel's value
/// count (a grey pixel's noise depends on its level under shot noise, and
/// clips differently), and blur's sub-frames move the markers. The
/// tracker renders full views as marker windows by the same rule.
pub fn window_fidelity(scenario: &Scenario) -> WindowFidelity {
    if scenario.noise().touches_pixels() {
        WindowFidelity::EveryPixel
    } else {
        WindowFidelity::Markers
    }
}

/// Name and backend of the adapter, for summary.json and the log.
pub fn adapter_info(ctx: &GpuContext) -> AdapterInfo {
    AdapterInfo {
        name: ctx.info.name.clone(),
        backend: format!("{:?}", ctx.info.backend),
    }
}

/// The rendered measurement: its parts, and the last collected frame.
pub struct Rendered {
    /// The renderer and the frames in flight on it.
    frames: FramePipeline,
    /// Which windows of each view a frame renders.
    roi: RoiTracker,
    /// Image noise and motion blur, and the host copies they alter.
    effects: SensorEffects,
    /// Where the blobs are found: the GPU moments or the CPU extractors.
    extraction: BlobExtraction,
    /// The blobs paired into observations.
    matching: StereoMatching,
    /// The last collected frame's images as measured (with noise or blur
    /// applied), when they were kept.
    images: Option<Vec<Image>>,
    /// The last collected frame's blobs, per view.
    blobs: Vec<Vec<Blob>>,
}

impl Rendered {
    /// Sets up the pipelines and targets for the scenario's 2m views on
    /// `ctx`.
    pub fn new(ctx: Arc<GpuContext>, scenario: &Scenario) -> Result<Self> {
        crate::render::check_distinct_colours(scenario)?;
        let intr = scenario.intrinsics();
        let views = 2 * scenario.followers().len();
        let options = RenderOptions {
            msaa: scenario.render().measure_msaa,
            ..*scenario.render()
        };
        let renderer = Renderer::new(&ctx, intr.width, intr.height, views, &options)?;
        let extraction = BlobExtraction::new(&ctx, &renderer, scenario)?;
        Ok(Self {
            frames: FramePipeline::new(ctx, renderer),
            roi: RoiTracker::new(scenario, extraction.on_gpu()),
            effects: SensorEffects::new(),
            extraction,
            matching: StereoMatching::new(scenario),
            images: None,
            blobs: Vec::new(),
        })
    }

    /// The faults a test injects ([`crate::sim::Faults`]): the GPU device
    /// destroyed at the first frame at or after `gpu_loss_at`; `roi_still`'s
    /// marker taken by the region-of-interest speed bound to stand still
    /// (the full-frame fallback then finds it when it moves faster than its
    /// windows allow).
    #[doc(hidden)]
    pub fn with_faults(&mut self, faults: &crate::sim::Faults) {
        self.frames.inject_gpu_loss_at(faults.gpu_loss_at);
        self.roi.still = faults.roi_still;
    }

    /// Outputs will want the images of every n-th frame (from the first):
    /// those frames are rendered whole and read back.
    pub fn keep_images_every(&mut self, n: usize) {
        self.frames.keep_images_every(n);
    }

    /// The last collected frame's images (F1 left, F1 right, …) as
    /// measured, where they were kept: the frames
    /// [`Rendered::keep_images_every`] asks for, and frames rendered whole
    /// that image noise or motion blur alters; otherwise empty (the
    /// extractor read the images where the readback left them, or only
    /// windows of them were rendered).
    pub fn images(&self) -> &[Image] {
        self.images.as_deref().unwrap_or_default()
    }

    /// The last collected frame's blobs, per view.
    pub fn blobs(&self) -> &[Vec<Blob>] {
        &self.blobs
    }

    /// Waits for a frame's readout, finds its blobs, and renders again
    /// whole the views whose windows did not settle them.
    fn finish_readout(&mut self, scenario: &Scenario, frame: InFlight) -> Result<WorldSnapshot> {
        let wanted = self.frames.wants_images(frame.index);
        let mut extracted = self.extract_frame(scenario, &frame, wanted)?;
        let unsettled = self.roi.unsettled(scenario, &frame.world, &frame.plan, &extracted);
        if !unsettled.is_empty() {
            let again = self
                .frames
                .redraw_whole(scenario, &frame, &unsettled, &mut self.extraction)?;
            let whole = self.extract_frame(scenario, &again, false)?;
            for v in unsettled {
                extracted[v] = whole[v].clone();
            }
        }
        self.effects.frame_collected(scenario);
        self.blobs = extracted.into_iter().map(|e| e.blobs).collect();
        self.roi.update(scenario, &frame.world, &self.blobs);
        Ok(frame.world)
    }

    /// The blobs of a frame's rendered windows (views not rendered give
    /// none); keeps the images where an output wants them or they were
    /// noised whole.
    fn extract_frame(&mut self, scenario: &Scenario, frame: &InFlight, wanted: bool) -> Result<Vec<Extracted>> {
        // The moments' blobs are settled with what the follower believes.
        let intr = *self.extraction.believed();
        match &frame.stage {
            Stage::Drawn => unreachable!("the readout was started"),
            Stage::Blurred => {
                self.effects
                    .render_blurred(&mut self.frames, scenario, &frame.world, &frame.plan.windows)?;
                Ok(self.extract_host(scenario, &frame.plan))
            }
            Stage::Copying if scenario.noise().adds_image_noise() => {
                let effects = &mut self.effects;
                self.frames.finish_readback(|views| effects.copy(views))?;
                Ok(self.extract_host(scenario, &frame.plan))
            }
            Stage::Copying => {
                // Extracted where the windows lie (the mapped buffer);
                // copied to the host only for the outputs that want them.
                let (extraction, images) = (&mut self.extraction, &mut self.images);
                self.frames.finish_readback(|views| {
                    *images = wanted.then(|| kept(images.take(), views));
                    extraction.extract(views)
                })
            }
            Stage::Moments { blobs, images: false } => {
                self.images = None;
                Ok(self.extraction.settle(blobs, None, &frame.plan.windows, &intr))
            }
            Stage::Moments { blobs, images: true } => {
                let (extraction, images) = (&mut self.extraction, &mut self.images);
                self.frames.finish_readback(|views| {
                    *images = wanted.then(|| kept(images.take(), views));
                    extraction.settle(blobs, Some(views), &frame.plan.windows, &intr)
                })
            }
        }
    }

    /// The blobs of the host copies as the sensor measures them; the
    /// images kept when the frame was rendered whole.
    fn extract_host(&mut self, scenario: &Scenario, plan: &Plan) -> Vec<Extracted> {
        let views = self.effects.measured(scenario, &plan.windows);
        let extracted = self.extraction.extract(&views);
        let all_whole = plan.coverage.iter().all(|&c| c == Coverage::Whole);
        self.images = all_whole.then(|| kept(self.images.take(), &views));
        extracted
    }
}

/// Views rendered whole as the images kept, in the buffers of those kept
/// before where there are some.
fn kept(before: Option<Vec<Image>>, views: &[ViewRgba<'_>]) -> Vec<Image> {
    let mut images = before.unwrap_or_default();
    copy_whole_views(&mut images, views);
    images
}

impl Measurement for Rendered {
    fn name(&self) -> &'static str {
        "rendered"
    }

    fn submit(&mut self, scenario: &Scenario, world: WorldSnapshot) -> Result<()> {
        assert!(
            self.frames.in_flight() < self.max_in_flight(),
            "too many frames in flight"
        );
        self.frames.lose_device_if_due(world.t);
        self.frames.read_out_last(scenario, &mut self.extraction)?;
        let index = self.frames.next_index();
        let plan = self.roi.plan(scenario, &world, index, self.frames.wants_images(index));
        self.frames.submit(scenario, world, plan)
    }

    fn collect(&mut self, scenario: &Scenario) -> Result<Option<Measured>> {
        let Some(frame) = self.frames.oldest(scenario, &mut self.extraction)? else {
            return Ok(None);
        };
        let world = self.finish_readout(scenario, frame)?;
        let set = self
            .matching
            .matched(scenario, &world, &self.blobs, self.extraction.believed());
        Ok(Some(Measured { world, set }))
    }

    fn in_flight(&self) -> usize {
        self.frames.in_flight()
    }

    fn max_in_flight(&self) -> usize {
        FramePipeline::DEPTH
    }

    fn adapter(&self) -> Option<AdapterInfo> {
        Some(adapter_info(self.frames.ctx()))
    }

    fn roi(&self) -> Option<RoiCounts> {
        self.roi.counts()
    }

    fn frames_rendered(&self) -> usize {
        self.frames.collected()
    }

    fn images(&self) -> &[Image] {
        Rendered::images(self)
    }
}
