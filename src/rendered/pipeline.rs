//! The frames in flight: the renderer, and the frames submitted to it and
//! not yet collected.
//!
//! Frames are pipelined one deep: a frame is drawn when it is submitted,
//! and its readout (the copy of its images, or the GPU moments) is
//! submitted before the next frame is drawn into the same targets, so
//! that the CPU extracts frame k while the GPU draws frame k + 1. The work
//! per frame and its order are the same either way, so a pipelined run
//! measures exactly what an unpipelined one does.
//!
//! The render targets hold one frame, so whatever draws into them again
//! (a frame's views redrawn whole when their windows did not settle a
//! marker, [`super::roi`]) leaves the frame drawn after it to be drawn
//! again before its readout.

use std::collections::VecDeque;
use std::sync::Arc;

use super::extraction::BlobExtraction;
use super::roi::{Coverage, Plan};
use super::window_fidelity;
use crate::error::Result;
use crate::render::moments::MomentBlobs;
use crate::render::{GpuContext, Renderer, stereo_frame};
use crate::scenario::Scenario;
use crate::vision::image::{Rect, ViewRgba};
use crate::world::WorldSnapshot;

/// A frame submitted and not yet collected.
pub(super) struct InFlight {
    /// The world it shows.
    pub(super) world: WorldSnapshot,
    /// Its index among the frames submitted.
    pub(super) index: usize,
    /// The windows it renders.
    pub(super) plan: Plan,
    /// How far it has got.
    pub(super) stage: Stage,
    /// A later frame was drawn over its targets: draw it again before its
    /// readout.
    redraw: bool,
}

/// How far a frame in flight has got on the GPU.
pub(super) enum Stage {
    /// Drawn; nothing read yet. The render targets hold it.
    Drawn,
    /// The copy of its windows is in flight (CPU extraction).
    Copying,
    /// Its moments are read (per view: the blobs they settle, and the
    /// robots the CPU extractor must decide), and with `images` the copy
    /// of its windows is in flight.
    Moments { blobs: Vec<MomentBlobs>, images: bool },
    /// Not drawn: a motion-blurred frame renders its sub-frames, each read
    /// back at once, when it is collected.
    Blurred,
}

/// The renderer and the frames in flight on it.
pub(super) struct FramePipeline {
    /// The run's GPU context, shared with the frame writer.
    ctx: Arc<GpuContext>,
    /// Its render targets hold the frame drawn last.
    renderer: Renderer,
    /// Frames submitted so far (the index of the next).
    submitted: usize,
    /// Frames submitted and not collected, oldest first: at most
    /// [`FramePipeline::DEPTH`], the one whose readout is in flight and
    /// the one drawn after it.
    in_flight: VecDeque<InFlight>,
    /// Frames (index mod n = 0) whose images an output wants.
    images_every: Option<usize>,
    /// Test hook: the device is destroyed at the first frame at or after
    /// this simulated time, as a driver reset or a lost eGPU would.
    gpu_loss_at: Option<f64>,
}

impl FramePipeline {
    /// Frames that may be in flight at once.
    pub(super) const DEPTH: usize = 2;

    pub(super) fn new(ctx: Arc<GpuContext>, renderer: Renderer) -> Self {
        Self {
            ctx,
            renderer,
            submitted: 0,
            in_flight: VecDeque::new(),
            images_every: None,
            gpu_loss_at: None,
        }
    }

    pub(super) fn ctx(&self) -> &GpuContext {
        &self.ctx
    }

    /// See [`super::Rendered::with_faults`].
    pub(super) fn inject_gpu_loss_at(&mut self, t: Option<f64>) {
        self.gpu_loss_at = t;
    }

    /// See [`super::Rendered::keep_images_every`].
    pub(super) fn keep_images_every(&mut self, n: usize) {
        self.images_every = Some(n.max(1));
    }

    /// Whether an output wants the images of frame `index`.
    pub(super) fn wants_images(&self, index: usize) -> bool {
        self.images_every.is_some_and(|n| index.is_multiple_of(n))
    }

    /// Frames submitted and not yet collected.
    pub(super) fn in_flight(&self) -> usize {
        self.in_flight.len()
    }

    /// Frames collected so far.
    pub(super) fn collected(&self) -> usize {
        self.submitted - self.in_flight.len()
    }

    /// The index the next frame submitted gets.
    pub(super) fn next_index(&self) -> usize {
        self.submitted
    }

    /// The test hook's loss of the device, where it is due at simulated
    /// time `t`.
    pub(super) fn lose_device_if_due(&self, t: f64) {
        if self.gpu_loss_at.is_some_and(|at| t >= at) {
            self.ctx.device.destroy();
        }
    }

    /// Starts the readout of the frame drawn last, if it is not started:
    /// the next frame is drawn over it.
    pub(super) fn read_out_last(&mut self, scenario: &Scenario, extraction: &mut BlobExtraction) -> Result<()> {
        if let Some(mut last) = self.in_flight.pop_back() {
            if matches!(last.stage, Stage::Drawn) {
                self.start_readout(scenario, &mut last, extraction)?;
            }
            self.in_flight.push_back(last);
        }
        Ok(())
    }

    /// Submits frame [`FramePipeline::next_index`], of `world`, rendering
    /// `plan`: drawn now, or with motion blur when it is collected.
    pub(super) fn submit(&mut self, scenario: &Scenario, world: WorldSnapshot, plan: Plan) -> Result<()> {
        let index = self.submitted;
        self.submitted += 1;
        let stage = if scenario.noise().blurs() {
            Stage::Blurred
        } else {
            self.draw(scenario, &world, &plan.windows)?;
            Stage::Drawn
        };
        self.in_flight.push_back(InFlight {
            world,
            index,
            plan,
            stage,
            redraw: false,
        });
        Ok(())
    }

    /// The oldest frame in flight, taken out, its readout started.
    pub(super) fn oldest(&mut self, scenario: &Scenario, extraction: &mut BlobExtraction) -> Result<Option<InFlight>> {
        let Some(mut frame) = self.in_flight.pop_front() else {
            return Ok(None);
        };
        if matches!(frame.stage, Stage::Drawn) {
            self.start_readout(scenario, &mut frame, extraction)?;
        }
        Ok(Some(frame))
    }

    /// The same frame as `frame` (collected), its views `views` whole and
    /// the rest not drawn at all, its readout started.
    pub(super) fn redraw_whole(
        &mut self,
        scenario: &Scenario,
        frame: &InFlight,
        views: &[usize],
        extraction: &mut BlobExtraction,
    ) -> Result<InFlight> {
        let count = 2 * scenario.followers().len();
        let mut plan = Plan {
            windows: vec![Vec::new(); count],
            coverage: vec![Coverage::Tracked; count],
        };
        let full = Rect::full(scenario.intrinsics().width, scenario.intrinsics().height);
        for &v in views {
            plan.windows[v] = vec![full];
            plan.coverage[v] = Coverage::Whole;
        }
        let mut again = InFlight {
            world: frame.world.clone(),
            index: frame.index,
            plan,
            stage: match frame.stage {
                Stage::Blurred => Stage::Blurred,
                _ => Stage::Drawn,
            },
            redraw: false,
        };
        if matches!(again.stage, Stage::Drawn) {
            self.draw(scenario, &again.world, &again.plan.windows)?;
            self.start_readout(scenario, &mut again, extraction)?;
            // Drawn over the frame drawn after this one.
            for later in self.in_flight.iter_mut() {
                if matches!(later.stage, Stage::Drawn) {
                    later.redraw = true;
                }
            }
        }
        Ok(again)
    }

    /// Draws `windows` of every view of `world`.
    pub(super) fn draw(&mut self, scenario: &Scenario, world: &WorldSnapshot, windows: &[Vec<Rect>]) -> Result<()> {
        let (scene, specs) = stereo_frame(scenario, world);
        self.renderer
            .draw_windows(&self.ctx, &scene, &specs, windows, window_fidelity(scenario))
    }

    /// Submits the copy of the first `views` views' rendered windows.
    pub(super) fn start_readback(&mut self, views: usize) {
        self.renderer.start_readback(&self.ctx, views);
    }

    /// Waits for the copy [`FramePipeline::start_readback`] submitted and
    /// reads its windows where they lie.
    pub(super) fn finish_readback<R>(&mut self, read: impl FnOnce(&[ViewRgba<'_>]) -> R) -> Result<R> {
        self.renderer.finish_window_readback(&self.ctx, read)
    }

    /// Submits the readout of a drawn frame: the copy of its windows, or
    /// on the GPU path its moments (read now, while the targets still hold
    /// it) and the copy where the moments cannot settle a view or an
    /// output wants the images.
    fn start_readout(
        &mut self,
        scenario: &Scenario,
        frame: &mut InFlight,
        extraction: &mut BlobExtraction,
    ) -> Result<()> {
        if frame.redraw {
            self.draw(scenario, &frame.world, &frame.plan.windows)?;
            frame.redraw = false;
        }
        let views = 2 * scenario.followers().len();
        if !extraction.on_gpu() {
            self.start_readback(views);
            frame.stage = Stage::Copying;
            return Ok(());
        }
        let blobs = extraction.measure_moments(&self.ctx, &frame.plan.windows)?;
        let images = self.wants_images(frame.index) || blobs.iter().any(|b| !b.needs_cpu.is_empty());
        if images {
            self.start_readback(views);
        }
        frame.stage = Stage::Moments { blobs, images };
        Ok(())
    }
}
