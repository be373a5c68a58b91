//! Measurement through pixels: render every follower's stereo pair (one
//! submission), apply the image noise models, extract the marker blobs,
//! match them into (x1, x2, y). Every loss is checked against the true
//! scene (`vision::truth`) so that a user can tell an occlusion from an
//! extractor failure. This layer joins the loop's [`Measurement`] trait
//! to the renderer; neither of them names the other.
//!
//! Frames are pipelined one deep: a frame is drawn when it is submitted,
//! and its readout (the copy of its images, or the GPU moments) is
//! submitted before the next frame is drawn into the same targets, so
//! that the CPU extracts frame k while the GPU draws frame k + 1. The work
//! per frame and its order are the same either way, so a pipelined run
//! measures exactly what an unpipelined one does.

use std::collections::VecDeque;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::render::moments::{GpuMoments, blobs_from_moments};
use crate::render::scene::marker_palette;
use crate::render::{GpuContext, Renderer, stereo_frame};
use crate::scenario::{Extraction, RenderOptions, Scenario, VelocitySource};
use crate::sim::{AdapterInfo, Measured, Measurement, MeasurementSet, NeighbourMeasurement, OwnMarker};
use crate::vision::camera::Intrinsics;
use crate::vision::extract::{Blob, Extractor, ExtractorParams};
use crate::vision::image::{Image, ImageRgba, copy_views};
use crate::vision::noise::{ImageNoise, NoiseKey, Window, jitter_observation};
use crate::vision::stereo_match::{MatchParams, match_pair};
use crate::vision::truth::loss_cause;
use crate::world::WorldSnapshot;

/// Name and backend of the adapter, for summary.json and the log.
pub fn adapter_info(ctx: &GpuContext) -> AdapterInfo {
    AdapterInfo {
        name: ctx.info.name.clone(),
        backend: format!("{:?}", ctx.info.backend),
    }
}

/// The rendered measurement and the GPU objects it keeps between frames.
pub struct Rendered {
    /// The run's GPU context, shared with the frame writer.
    ctx: Arc<GpuContext>,
    renderer: Renderer,
    /// One extractor (scratch buffers) per worker thread.
    extractors: Vec<Extractor>,
    match_params: MatchParams,
    noise: ImageNoise,
    /// Frames whose images have been noised: the frame of the next one's
    /// [`NoiseKey`].
    noised_frames: u64,
    jitter_rng: ChaCha8Rng,
    /// Centroid jitter of the own markers, a stream of its own so that the
    /// neighbours' draws do not depend on whether the own marker is seen.
    own_jitter_rng: ChaCha8Rng,
    /// Frames submitted so far (the index of the next).
    submitted: usize,
    /// Frames submitted and not collected, oldest first: at most two, the
    /// one whose readout is in flight and the one drawn after it.
    in_flight: VecDeque<InFlight>,
    /// The last collected frame's images as measured (with noise or blur
    /// applied), when they were read back to the host.
    images: Vec<Image>,
    /// Whether `images` holds the last collected frame.
    have_images: bool,
    /// The last frame's blobs, per view.
    blobs: Vec<Vec<Blob>>,
    /// Sub-frame accumulator for motion blur.
    accumulator: Vec<Vec<u32>>,
    /// The GPU extraction, when the scenario allows it.
    moments: Option<GpuMoments>,
    /// Frames (index mod n = 0) whose images an output wants.
    images_every: Option<usize>,
    /// Test hook: the device is destroyed at the first frame at or after
    /// this simulated time, as a driver reset or a lost eGPU would.
    gpu_loss_at: Option<f64>,
}

/// A frame submitted and not yet collected.
struct InFlight {
    world: WorldSnapshot,
    /// Its index among the frames submitted.
    index: usize,
    stage: Stage,
}

/// How far a frame in flight has got on the GPU.
enum Stage {
    /// Drawn; nothing read yet. The render targets hold it.
    Drawn,
    /// The copy of its images is in flight (CPU extraction).
    Copying,
    /// Its moments are read (per view: the blobs, or `None` where the CPU
    /// extractor must decide), and with `images` the copy of its images is
    /// in flight.
    Moments {
        blobs: Vec<Option<Vec<Blob>>>,
        images: bool,
    },
    /// Not drawn: a motion-blurred frame renders its sub-frames, each read
    /// back at once, when it is collected.
    Blurred,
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
        let palette = marker_palette(scenario.robot_count());
        let workers = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, views);
        let mut jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        jitter_rng.set_stream(1);
        let mut own_jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        own_jitter_rng.set_stream(4);
        let extractors: Vec<Extractor> = (0..workers)
            .map(|_| Extractor::new(ExtractorParams::default(), palette.clone()))
            .collect();
        // Image noise and motion blur act on host images: those runs read
        // every image back whatever the setting.
        let on_gpu = match scenario.render().extract {
            Extraction::Gpu => true,
            Extraction::Cpu => false,
            Extraction::Auto => ctx.info.device_type != wgpu::DeviceType::Cpu,
        };
        let moments = if on_gpu && !scenario.noise().touches_pixels() {
            Some(GpuMoments::new(&ctx, &renderer, &extractors[0])?)
        } else {
            None
        };
        Ok(Self {
            ctx,
            renderer,
            extractors,
            match_params: MatchParams::default(),
            noise: ImageNoise::new(),
            noised_frames: 0,
            jitter_rng,
            own_jitter_rng,
            submitted: 0,
            in_flight: VecDeque::new(),
            images: Vec::new(),
            have_images: false,
            blobs: Vec::new(),
            accumulator: Vec::new(),
            moments,
            images_every: None,
            gpu_loss_at: None,
        })
    }

    /// Test hook: destroys the GPU device at the first frame at or after
    /// simulated time `t`.
    pub fn inject_gpu_loss_at(&mut self, t: Option<f64>) {
        self.gpu_loss_at = t;
    }

    /// Outputs will want the images of every n-th frame (from the first):
    /// the GPU extraction reads those back too.
    pub fn keep_images_every(&mut self, n: usize) {
        self.images_every = Some(n.max(1));
    }

    /// The last collected frame's images (F1 left, F1 right, …) as
    /// measured. Only host copies are kept: those of the frames
    /// [`Rendered::keep_images_every`] asks for, and of every frame that
    /// image noise or motion blur alters; otherwise empty (the extractor
    /// read the images where the readback left them).
    pub fn images(&self) -> &[Image] {
        if self.have_images { &self.images } else { &[] }
    }

    /// The last collected frame's blobs, per view.
    pub fn blobs(&self) -> &[Vec<Blob>] {
        &self.blobs
    }

    fn wants_images(&self, index: usize) -> bool {
        self.images_every.is_some_and(|n| index.is_multiple_of(n))
    }

    /// Submits the readout of a drawn frame: the copy of its images, or on
    /// the GPU path its moments (read now, while the targets still hold
    /// it) and the copy where the moments cannot settle a view or an
    /// output wants the images.
    fn start_readout(&mut self, scenario: &Scenario, frame: &mut InFlight) -> Result<()> {
        let views = 2 * scenario.followers().len();
        let Some(moments) = self.moments.as_mut() else {
            self.renderer.start_readback(&self.ctx, views);
            frame.stage = Stage::Copying;
            return Ok(());
        };
        let intr = *scenario.intrinsics();
        let min_pixels = self.extractors[0].params().min_pixels;
        let blobs: Vec<Option<Vec<Blob>>> = moments
            .measure(&self.ctx, views)?
            .iter()
            .map(|m| blobs_from_moments(m, min_pixels, &intr).ok())
            .collect();
        let images = self.wants_images(frame.index) || blobs.iter().any(Option::is_none);
        if images {
            self.renderer.start_readback(&self.ctx, views);
        }
        frame.stage = Stage::Moments { blobs, images };
        Ok(())
    }

    /// Waits for a frame's readout and finds its blobs.
    fn finish_readout(&mut self, scenario: &Scenario, frame: InFlight) -> Result<WorldSnapshot> {
        let intr = *scenario.intrinsics();
        let noise = *scenario.noise();
        let wanted = self.wants_images(frame.index);
        match frame.stage {
            Stage::Drawn => unreachable!("the readout was started"),
            Stage::Blurred => {
                self.render_blurred(scenario, &frame.world)?;
                self.extract_host_images(scenario);
            }
            Stage::Copying if noise.adds_image_noise() => {
                let images = &mut self.images;
                self.renderer
                    .finish_readback(&self.ctx, |views| copy_views(images, views))?;
                self.extract_host_images(scenario);
            }
            Stage::Copying => {
                // Extracted where the images lie (the mapped buffer); copied
                // to the host only for the outputs that want them.
                let (extractors, images) = (&mut self.extractors, &mut self.images);
                self.blobs = self.renderer.finish_readback(&self.ctx, |views| {
                    if wanted {
                        copy_views(images, views);
                    }
                    extract_all(extractors, views, &intr)
                })?;
                self.have_images = wanted;
            }
            Stage::Moments { blobs, images: false } => {
                self.blobs = blobs.into_iter().map(|b| b.expect("every view settled")).collect();
                self.have_images = false;
            }
            Stage::Moments { blobs, images: true } => {
                let (extractor, images) = (&mut self.extractors[0], &mut self.images);
                self.blobs = self.renderer.finish_readback(&self.ctx, |views| {
                    if wanted {
                        copy_views(images, views);
                    }
                    blobs
                        .into_iter()
                        .zip(views)
                        .map(|(b, view)| b.unwrap_or_else(|| extractor.extract(view, &intr)))
                        .collect()
                })?;
                self.have_images = wanted;
            }
        }
        Ok(frame.world)
    }

    /// The host images with the image noise added, and their blobs.
    fn extract_host_images(&mut self, scenario: &Scenario) {
        let noise = scenario.noise();
        if noise.adds_image_noise() {
            for (view, img) in self.images.iter_mut().enumerate() {
                let key = NoiseKey {
                    seed: scenario.seed(),
                    frame: self.noised_frames,
                    view: view as u64,
                };
                let window = Window::full(img.width);
                self.noise
                    .apply(&mut img.rgba, window, noise.pixel_sigma, noise.full_well, key);
            }
            self.noised_frames += 1;
        }
        let views: Vec<ImageRgba<'_>> = self.images.iter().map(Image::view).collect();
        self.blobs = extract_all(&mut self.extractors, &views, scenario.intrinsics());
        self.have_images = true;
    }

    /// Renders a frame as the average of sub-frames over the exposure into
    /// the host images.
    fn render_blurred(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> Result<()> {
        let noise = scenario.noise();
        let subframes = noise.blur_subframes;
        for k in 0..subframes {
            // Sub-frame k at t − δ: followers stepped back along q̇, leaders
            // on their trajectories; the cameras move with the followers.
            let delta = noise.exposure_s * (subframes - 1 - k) as f64 / (subframes - 1) as f64;
            let shifted = world.earlier(scenario, delta);
            let (scene, specs) = stereo_frame(scenario, &shifted);
            self.renderer.draw(&self.ctx, &scene, &specs)?;
            self.renderer.start_readback(&self.ctx, specs.len());
            let (images, accumulator) = (&mut self.images, &mut self.accumulator);
            self.renderer.finish_readback(&self.ctx, |views| {
                if k == 0 {
                    copy_views(images, views);
                    accumulator.resize_with(views.len(), Vec::new);
                    for (acc, view) in accumulator.iter_mut().zip(views) {
                        acc.clear();
                        acc.extend(view.data.iter().map(|&v| v as u32));
                    }
                } else {
                    for (acc, view) in accumulator.iter_mut().zip(views) {
                        for (a, &v) in acc.iter_mut().zip(view.data) {
                            *a += v as u32;
                        }
                    }
                }
            })?;
        }
        let n = subframes;
        for (img, acc) in self.images.iter_mut().zip(&self.accumulator) {
            for (v, &a) in img.rgba.iter_mut().zip(acc) {
                *v = ((a + n / 2) / n) as u8;
            }
        }
        Ok(())
    }

    /// Stereo matching of the last frame's blobs, with the ground truth of
    /// every loss.
    fn matched(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> MeasurementSet {
        let noise = scenario.noise();
        let intr = *scenario.intrinsics();
        let stereo = scenario.controller_stereo();
        let r = scenario.marker().radius;
        let baseline = scenario.mount().baseline;
        let exact_velocity = scenario.velocity() == VelocitySource::Exact;
        let followers = (0..scenario.followers().len())
            .map(|i| {
                let find = |view: usize, j: usize| self.blobs[view].iter().find(|b| b.robot == j);
                scenario
                    .graph()
                    .neighbours(i)
                    .map(|(j, _)| {
                        let observation = match_pair(
                            find(2 * i, j),
                            find(2 * i + 1, j),
                            &intr,
                            &stereo,
                            r,
                            &self.match_params,
                        )
                        .map(|o| jitter_observation(&o, noise.centroid_sigma_px, &mut self.jitter_rng));
                        let ground_truth = observation
                            .is_err()
                            .then(|| loss_cause(&intr, baseline, r, &world.cameras[i], &world.markers(), j));
                        NeighbourMeasurement {
                            robot: j,
                            observation,
                            velocity_cam: exact_velocity
                                .then(|| world.cameras[i].rotate_to_camera(&world.robots[j].marker_velocity)),
                            ground_truth,
                        }
                    })
                    .collect()
            })
            .collect();
        let own = (0..scenario.followers().len())
            .map(|i| {
                let find = |view: usize| self.blobs[view].iter().find(|b| b.robot == i);
                let (left, right) = (find(2 * i), find(2 * i + 1));
                let observation = match_pair(left, right, &intr, &stereo, r, &self.match_params)
                    .map(|o| jitter_observation(&o, noise.centroid_sigma_px, &mut self.own_jitter_rng))
                    .ok()?;
                Some(OwnMarker {
                    observation,
                    area_px: Some([left?.area_px, right?.area_px]),
                })
            })
            .collect();
        MeasurementSet {
            t: world.t,
            followers,
            own,
            cameras: world.cameras.clone(),
        }
    }
}

/// The blobs of every view, the views split over the workers (one
/// extractor each).
fn extract_all(extractors: &mut [Extractor], views: &[ImageRgba<'_>], intr: &Intrinsics) -> Vec<Vec<Blob>> {
    let per = views.len().div_ceil(extractors.len()).max(1);
    let mut blobs: Vec<Vec<Blob>> = vec![Vec::new(); views.len()];
    std::thread::scope(|scope| {
        for ((ex, imgs), out) in extractors.iter_mut().zip(views.chunks(per)).zip(blobs.chunks_mut(per)) {
            scope.spawn(move || {
                for (img, o) in imgs.iter().zip(out) {
                    *o = ex.extract(img, intr);
                }
            });
        }
    });
    blobs
}

impl Measurement for Rendered {
    fn name(&self) -> &'static str {
        "rendered"
    }

    fn submit(&mut self, scenario: &Scenario, world: WorldSnapshot) -> Result<()> {
        assert!(self.in_flight.len() < self.max_in_flight(), "too many frames in flight");
        if self.gpu_loss_at.is_some_and(|at| world.t >= at) {
            self.ctx.device.destroy();
        }
        // The frame drawn last is read out before this one is drawn over it.
        if let Some(mut last) = self.in_flight.pop_back() {
            if matches!(last.stage, Stage::Drawn) {
                self.start_readout(scenario, &mut last)?;
            }
            self.in_flight.push_back(last);
        }
        let index = self.submitted;
        self.submitted += 1;
        let stage = if scenario.noise().blurs() {
            Stage::Blurred
        } else {
            let (scene, specs) = stereo_frame(scenario, &world);
            self.renderer.draw(&self.ctx, &scene, &specs)?;
            Stage::Drawn
        };
        self.in_flight.push_back(InFlight { world, index, stage });
        Ok(())
    }

    fn collect(&mut self, scenario: &Scenario) -> Result<Option<Measured>> {
        let Some(mut frame) = self.in_flight.pop_front() else {
            return Ok(None);
        };
        if matches!(frame.stage, Stage::Drawn) {
            self.start_readout(scenario, &mut frame)?;
        }
        let world = self.finish_readout(scenario, frame)?;
        let set = self.matched(scenario, &world);
        Ok(Some(Measured { world, set }))
    }

    fn in_flight(&self) -> usize {
        self.in_flight.len()
    }

    fn max_in_flight(&self) -> usize {
        2
    }

    fn adapter(&self) -> Option<AdapterInfo> {
        Some(adapter_info(&self.ctx))
    }

    fn frames_rendered(&self) -> usize {
        self.submitted - self.in_flight.len()
    }

    fn images(&self) -> &[Image] {
        Rendered::images(self)
    }
}
