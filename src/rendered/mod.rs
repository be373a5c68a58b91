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
use crate::render::moments::{GpuMoments, MomentBlobs, blob_from_moments, blobs_from_moments, moments_in_box};
use crate::render::scene::marker_palette;
use crate::render::{GpuContext, Renderer, WindowFidelity, stereo_frame};
use crate::scenario::{Extraction, RenderOptions, Scenario};
use crate::sim::{AdapterInfo, Measured, Measurement, MeasurementSet, NeighbourMeasurement, OwnMarker, RoiCounts};
use crate::vision::camera::Intrinsics;
use crate::vision::extract::{Blob, Extracted, Extractor, ExtractorParams, refine_window};
use crate::vision::image::{Image, Rect, ViewRgba, ViewWindows, copy_whole_views};
use crate::vision::noise::{ImageNoise, NoiseKey, Window, jitter_observation};
use crate::vision::stereo_match::{MatchParams, match_pair};
use crate::vision::truth::loss_cause;
use crate::vision::undistort::{UndistortMap, rig_maps};
use crate::world::WorldSnapshot;
use roi::{Coverage, Plan, RoiTracker};
pub use roi::{marker_windows, still_windows};

mod roi;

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

/// The rendered measurement and the GPU objects it keeps between frames.
pub struct Rendered {
    /// The run's GPU context, shared with the frame writer.
    ctx: Arc<GpuContext>,
    renderer: Renderer,
    /// One extractor (scratch buffers) per worker thread.
    extractors: Vec<Extractor>,
    /// The cameras as the extractor and the matcher believe them.
    vision: VisionCalibration,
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
    /// Which windows of each view a frame renders.
    roi: RoiTracker,
    /// Host copies of the last frame's rendered windows, per view, where
    /// image noise or motion blur alters them.
    host: Vec<ViewWindows>,
    /// The last collected frame's images as measured (with noise or blur
    /// applied), when they were kept.
    images: Vec<Image>,
    /// Whether `images` holds the last collected frame.
    have_images: bool,
    /// The last frame's blobs, per view.
    blobs: Vec<Vec<Blob>>,
    /// Sub-frame accumulator for motion blur, per view and window.
    accumulator: Vec<Vec<Vec<u32>>>,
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
    /// The windows it renders.
    plan: Plan,
    stage: Stage,
    /// A later frame was drawn over its targets: draw it again before its
    /// readout.
    redraw: bool,
}

/// How far a frame in flight has got on the GPU.
enum Stage {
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
            // Moments are image-plane sums: through a lens, the CPU.
            Extraction::Auto => ctx.info.device_type != wgpu::DeviceType::Cpu && !scenario.uses_lens_model(),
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
            vision: VisionCalibration::new(scenario),
            match_params: MatchParams::default(),
            noise: ImageNoise::new(),
            noised_frames: 0,
            jitter_rng,
            own_jitter_rng,
            submitted: 0,
            in_flight: VecDeque::new(),
            roi: RoiTracker::new(scenario, moments.is_some()),
            host: Vec::new(),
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

    /// Test hook: the region-of-interest speed bound takes `robot`'s marker
    /// to stand still (the full-frame fallback then finds it when it moves
    /// faster than its windows allow).
    pub fn inject_roi_still(&mut self, robot: Option<usize>) {
        self.roi.still = robot;
    }

    /// Outputs will want the images of every n-th frame (from the first):
    /// those frames are rendered whole and read back.
    pub fn keep_images_every(&mut self, n: usize) {
        self.images_every = Some(n.max(1));
    }

    /// The last collected frame's images (F1 left, F1 right, …) as
    /// measured, where they were kept: the frames
    /// [`Rendered::keep_images_every`] asks for, and frames rendered whole
    /// that image noise or motion blur alters; otherwise empty (the
    /// extractor read the images where the readback left them, or only
    /// windows of them were rendered).
    pub fn images(&self) -> &[Image] {
        if self.have_images { &self.images } else { &[] }
    }

    /// The last collected frame's blobs, per view.
    pub fn blobs(&self) -> &[Vec<Blob>] {
        &self.blobs
    }

    /// What region-of-interest tracking rendered so far (`None` with
    /// `[render] roi = false`).
    pub fn roi_counts(&self) -> Option<RoiCounts> {
        self.roi.counts()
    }

    fn wants_images(&self, index: usize) -> bool {
        self.images_every.is_some_and(|n| index.is_multiple_of(n))
    }

    /// Draws `windows` of every view of `world`.
    fn draw(&mut self, scenario: &Scenario, world: &WorldSnapshot, windows: &[Vec<Rect>]) -> Result<()> {
        let (scene, specs) = stereo_frame(scenario, world);
        self.renderer
            .draw_windows(&self.ctx, &scene, &specs, windows, window_fidelity(scenario))
    }

    /// Submits the readout of a drawn frame: the copy of its windows, or
    /// on the GPU path its moments (read now, while the targets still hold
    /// it) and the copy where the moments cannot settle a view or an
    /// output wants the images.
    fn start_readout(&mut self, scenario: &Scenario, frame: &mut InFlight) -> Result<()> {
        if frame.redraw {
            self.draw(scenario, &frame.world, &frame.plan.windows)?;
            frame.redraw = false;
        }
        let views = 2 * scenario.followers().len();
        if self.moments.is_none() {
            self.renderer.start_readback(&self.ctx, views);
            frame.stage = Stage::Copying;
            return Ok(());
        }
        let blobs = self.measure_moments(scenario, &frame.plan.windows)?;
        let images = self.wants_images(frame.index) || blobs.iter().any(|b| !b.needs_cpu.is_empty());
        if images {
            self.renderer.start_readback(&self.ctx, views);
        }
        frame.stage = Stage::Moments { blobs, images };
        Ok(())
    }

    /// The GPU moments over the rendered `windows` of every view as the
    /// blobs they settle.
    fn measure_moments(&mut self, scenario: &Scenario, windows: &[Vec<Rect>]) -> Result<Vec<MomentBlobs>> {
        let intr = *scenario.intrinsics();
        let min_pixels = self.extractors[0].params().min_pixels;
        let moments = self.moments.as_mut().expect("the GPU extraction runs");
        Ok(moments
            .measure_windows(&self.ctx, windows)?
            .iter()
            .map(|m| blobs_from_moments(m, min_pixels, &intr))
            .collect())
    }

    /// Waits for a frame's readout, finds its blobs, and renders again
    /// whole the views whose windows did not settle them.
    fn finish_readout(&mut self, scenario: &Scenario, frame: InFlight) -> Result<WorldSnapshot> {
        let wanted = self.wants_images(frame.index);
        let key = self.noised_frames;
        let mut extracted = self.extract_frame(scenario, &frame, key, wanted)?;
        let unsettled = self.roi.unsettled(scenario, &frame.world, &frame.plan, &extracted);
        if !unsettled.is_empty() {
            let views = 2 * scenario.followers().len();
            let mut plan = Plan {
                windows: vec![Vec::new(); views],
                coverage: vec![Coverage::Tracked; views],
            };
            let full = Rect::full(scenario.intrinsics().width, scenario.intrinsics().height);
            for &v in &unsettled {
                plan.windows[v] = vec![full];
                plan.coverage[v] = Coverage::Whole;
            }
            // The same frame, its unsettled views whole and the rest not
            // drawn at all.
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
                self.start_readout(scenario, &mut again)?;
                // The frame drawn after this one must be drawn again.
                for later in self.in_flight.iter_mut() {
                    if matches!(later.stage, Stage::Drawn) {
                        later.redraw = true;
                    }
                }
            }
            let whole = self.extract_frame(scenario, &again, key, false)?;
            for v in unsettled {
                extracted[v] = whole[v].clone();
            }
        }
        if scenario.noise().adds_image_noise() {
            self.noised_frames += 1;
        }
        self.blobs = extracted.into_iter().map(|e| e.blobs).collect();
        self.roi.update(scenario, &frame.world, &self.blobs);
        Ok(frame.world)
    }

    /// The blobs of a frame's rendered windows (views not rendered give
    /// none); keeps the images where an output wants them or they were
    /// noised whole.
    fn extract_frame(
        &mut self,
        scenario: &Scenario,
        frame: &InFlight,
        key: u64,
        wanted: bool,
    ) -> Result<Vec<Extracted>> {
        let intr = *scenario.intrinsics();
        let noise = *scenario.noise();
        let all_whole = frame.plan.coverage.iter().all(|&c| c == Coverage::Whole);
        match &frame.stage {
            Stage::Drawn => unreachable!("the readout was started"),
            Stage::Blurred => {
                self.render_blurred(scenario, &frame.world, &frame.plan.windows)?;
                Ok(self.extract_host(scenario, &frame.plan, key, all_whole))
            }
            Stage::Copying if noise.adds_image_noise() => {
                let host = &mut self.host;
                self.renderer
                    .finish_window_readback(&self.ctx, |views| copy_host(host, views))?;
                Ok(self.extract_host(scenario, &frame.plan, key, all_whole))
            }
            Stage::Copying => {
                // Extracted where the windows lie (the mapped buffer);
                // copied to the host only for the outputs that want them.
                let (extractors, images, vision) = (&mut self.extractors, &mut self.images, &self.vision);
                let extracted = self.renderer.finish_window_readback(&self.ctx, |views| {
                    if wanted {
                        copy_whole_views(images, views);
                    }
                    extract_all(extractors, views, vision)
                })?;
                self.have_images = wanted;
                Ok(extracted)
            }
            Stage::Moments { blobs, images: false } => {
                self.have_images = false;
                Ok(blobs
                    .iter()
                    .zip(&frame.plan.windows)
                    .map(|(b, windows)| moments_extracted(b, None, windows, &intr))
                    .collect())
            }
            Stage::Moments { blobs, images: true } => {
                let (extractor, images) = (&mut self.extractors[0], &mut self.images);
                let extracted = self.renderer.finish_window_readback(&self.ctx, |views| {
                    if wanted {
                        copy_whole_views(images, views);
                    }
                    blobs
                        .iter()
                        .zip(views)
                        .zip(&frame.plan.windows)
                        .map(|((b, view), windows)| {
                            let cpu = (!b.needs_cpu.is_empty()).then(|| cpu_settled(extractor, view, b, &intr));
                            moments_extracted(b, cpu, windows, &intr)
                        })
                        .collect()
                })?;
                self.have_images = wanted;
                Ok(extracted)
            }
        }
    }

    /// The host windows with the image noise added (frame `key`), and
    /// their blobs; the images kept when the frame was rendered whole.
    fn extract_host(&mut self, scenario: &Scenario, plan: &Plan, key: u64, all_whole: bool) -> Vec<Extracted> {
        let noise = scenario.noise();
        if noise.adds_image_noise() {
            for (view, host) in self.host.iter_mut().enumerate() {
                if plan.windows[view].is_empty() {
                    continue;
                }
                let key = NoiseKey {
                    seed: scenario.seed(),
                    frame: key,
                    view: view as u64,
                };
                for (rect, rgba) in &mut host.windows {
                    self.noise.apply(
                        rgba,
                        Window::of(*rect, host.width),
                        noise.pixel_sigma,
                        noise.full_well,
                        key,
                    );
                }
            }
        }
        let views: Vec<ViewRgba<'_>> = self
            .host
            .iter()
            .zip(&plan.windows)
            .map(|(h, w)| {
                if w.is_empty() {
                    ViewRgba {
                        width: h.width,
                        height: h.height,
                        windows: Vec::new(),
                    }
                } else {
                    h.view()
                }
            })
            .collect();
        let extracted = extract_all(&mut self.extractors, &views, &self.vision);
        if all_whole {
            copy_whole_views(&mut self.images, &views);
            self.have_images = true;
        } else {
            self.have_images = false;
        }
        extracted
    }

    /// Renders `windows` of a frame as the average of sub-frames over the
    /// exposure into the host windows.
    fn render_blurred(&mut self, scenario: &Scenario, world: &WorldSnapshot, windows: &[Vec<Rect>]) -> Result<()> {
        let noise = scenario.noise();
        let subframes = noise.blur_subframes;
        for k in 0..subframes {
            // Sub-frame k at t − δ: followers stepped back along q̇, leaders
            // on their trajectories; the cameras move with the followers.
            let delta = noise.exposure_s * (subframes - 1 - k) as f64 / (subframes - 1) as f64;
            let shifted = world.earlier(scenario, delta);
            self.draw(scenario, &shifted, windows)?;
            self.renderer.start_readback(&self.ctx, windows.len());
            let (host, accumulator) = (&mut self.host, &mut self.accumulator);
            self.renderer.finish_window_readback(&self.ctx, |views| {
                if k == 0 {
                    host.resize_with(views.len(), ViewWindows::default);
                    accumulator.resize_with(views.len(), Vec::new);
                }
                for ((view, host), acc) in views.iter().zip(host.iter_mut()).zip(accumulator.iter_mut()) {
                    if view.windows.is_empty() {
                        continue;
                    }
                    if k == 0 {
                        host.copy_from(view);
                        acc.resize_with(host.windows.len(), Vec::new);
                        for (a, (_, rgba)) in acc.iter_mut().zip(&host.windows) {
                            a.clear();
                            a.extend(rgba.iter().map(|&v| v as u32));
                        }
                    } else {
                        for (a, w) in acc.iter_mut().zip(&view.windows) {
                            for (a, &v) in a.iter_mut().zip(w.rows().flatten()) {
                                *a += v as u32;
                            }
                        }
                    }
                }
            })?;
        }
        let n = subframes;
        for ((host, acc), windows) in self.host.iter_mut().zip(&self.accumulator).zip(windows) {
            if windows.is_empty() {
                continue;
            }
            for ((_, rgba), a) in host.windows.iter_mut().zip(acc) {
                for (v, &a) in rgba.iter_mut().zip(a) {
                    *v = ((a + n / 2) / n) as u8;
                }
            }
        }
        Ok(())
    }

    /// Stereo matching of the last frame's blobs, with the ground truth of
    /// every loss.
    fn matched(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> MeasurementSet {
        let noise = scenario.noise();
        let intr = *scenario.intrinsics();
        let believed = self.vision.intr;
        let stereo = scenario.controller_stereo();
        let r = scenario.marker().radius;
        let baseline = scenario.mount().baseline;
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
                            &believed,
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
                let observation = match_pair(left, right, &believed, &stereo, r, &self.match_params)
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

/// What the vision side believes of the cameras: the intrinsics (the
/// principal point may be off) and, where a lens or a calibration error
/// makes the image differ from the pinhole one, each camera's believed
/// lens tabulated over the image (left, right).
struct VisionCalibration {
    intr: Intrinsics,
    maps: Option<[Arc<UndistortMap>; 2]>,
}

impl VisionCalibration {
    fn new(scenario: &Scenario) -> Self {
        let rig = scenario.rig_calibration();
        Self {
            intr: rig.assumed,
            maps: rig_maps(&rig),
        }
    }

    /// The blobs of view `view` (F1 left, F1 right, …) in the pinhole image.
    fn extract(&self, extractor: &mut Extractor, img: &ViewRgba<'_>, view: usize) -> Extracted {
        match &self.maps {
            Some(maps) => extractor.extract_view_through(img, &self.intr, Some(&maps[view % 2])),
            None => extractor.extract_view(img, &self.intr),
        }
    }
}

/// The blobs of every view's windows, the views split over the workers
/// (one extractor each).
fn extract_all(extractors: &mut [Extractor], views: &[ViewRgba<'_>], vision: &VisionCalibration) -> Vec<Extracted> {
    let per = views.len().div_ceil(extractors.len()).max(1);
    let mut out: Vec<Extracted> = vec![
        Extracted {
            blobs: Vec::new(),
            cut: Vec::new(),
        };
        views.len()
    ];
    std::thread::scope(|scope| {
        for (chunk, ((ex, imgs), out)) in extractors
            .iter_mut()
            .zip(views.chunks(per))
            .zip(out.chunks_mut(per))
            .enumerate()
        {
            scope.spawn(move || {
                for (k, (img, o)) in imgs.iter().zip(out).enumerate() {
                    *o = vision.extract(ex, img, chunk * per + k);
                }
            });
        }
    });
    out
}

/// Copies every view's windows into the host copies.
fn copy_host(host: &mut Vec<ViewWindows>, views: &[ViewRgba<'_>]) {
    host.resize_with(views.len(), ViewWindows::default);
    for (h, v) in host.iter_mut().zip(views) {
        if !v.windows.is_empty() {
            h.copy_from(v);
        }
    }
}

/// The robots a view's moments leave to the CPU, settled by it: the CPU
/// extractor finds each one's component, and its blob is the moments
/// (`moments_in_box`, the shader's own arithmetic on the host) over that
/// component's box where those are compact, else the CPU's blob. Either
/// way a function of the pixels around the component alone, so a view
/// rendered as windows settles the robot as the whole view does.
fn cpu_settled(extractor: &mut Extractor, view: &ViewRgba<'_>, moments: &MomentBlobs, intr: &Intrinsics) -> Extracted {
    let mut cpu = extractor.extract_view(view, intr);
    let min_pixels = extractor.params().min_pixels;
    for blob in &mut cpu.blobs {
        if !moments.needs_cpu.iter().any(|n| n.robot() == blob.robot) {
            continue;
        }
        let Some(m) = moments_in_box(view, extractor, blob.robot, blob.bbox) else {
            continue;
        };
        if let Ok(Some(fixed)) = blob_from_moments(&m, blob.robot, min_pixels, intr) {
            *blob = fixed;
        }
    }
    cpu
}

/// A view's blobs: those its moments settle, and the CPU extractor's
/// (`cpu`) of the robots they leave to it; with the robots whose blob may
/// be cut by the rendered `windows` (a settled blob whose refinement window
/// is not inside one of them: pixels outside are not rendered).
fn moments_extracted(moments: &MomentBlobs, cpu: Option<Extracted>, windows: &[Rect], intr: &Intrinsics) -> Extracted {
    let left_to_cpu = |robot: usize| moments.needs_cpu.iter().any(|n| n.robot() == robot);
    let mut cut: Vec<usize> = moments
        .blobs
        .iter()
        .filter(|b| {
            let win = refine_window(b.bbox, intr.width, intr.height);
            !windows.iter().any(|r| r.contains_box(win))
        })
        .map(|b| b.robot)
        .collect();
    let mut blobs = moments.blobs.clone();
    if let Some(cpu) = cpu {
        blobs.extend(cpu.blobs.into_iter().filter(|b| left_to_cpu(b.robot)));
        cut.extend(cpu.cut.into_iter().filter(|&r| left_to_cpu(r)));
    }
    blobs.sort_by_key(|b| b.robot);
    cut.sort_unstable();
    Extracted { blobs, cut }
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
        let plan = self.roi.plan(scenario, &world, index, self.wants_images(index));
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

    fn roi(&self) -> Option<RoiCounts> {
        self.roi.counts()
    }

    fn frames_rendered(&self) -> usize {
        self.submitted - self.in_flight.len()
    }

    fn images(&self) -> &[Image] {
        Rendered::images(self)
    }
}
