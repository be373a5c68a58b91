//! Measurement through pixels: render every follower's stereo pair (one
//! submission), apply the image noise models, extract the marker blobs,
//! match them into (x1, x2, y). Every loss is checked against the true
//! scene so that a user can tell an occlusion from an extractor failure.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::AdapterInfo;
use super::measurement::{LossCause, Measurement, MeasurementSet, NeighbourMeasurement, WorldSnapshot};
use crate::error::Result;
use crate::render::moments::{GpuMoments, blobs_from_moments};
use crate::render::scene::marker_palette;
use crate::render::{Extraction, GpuContext, Image, RenderOptions, Renderer, stereo_frame};
use crate::scenario::Scenario;
use crate::vision::camera::sphere_image;
use crate::vision::extract::{Blob, Extractor, ExtractorParams};
use crate::vision::noise::{ImageNoise, jitter_observation};
use crate::vision::stereo_match::{MatchParams, match_pair};

/// The rendered measurement and the GPU objects it keeps between frames.
pub struct Rendered {
    ctx: GpuContext,
    renderer: Renderer,
    /// One extractor (scratch buffers) per worker thread.
    extractors: Vec<Extractor>,
    match_params: MatchParams,
    noise: ImageNoise,
    pixel_rng: ChaCha8Rng,
    jitter_rng: ChaCha8Rng,
    frames: usize,
    /// The last frame's images with noise or blur applied (empty when
    /// neither is on: the renderer's own images are measured).
    images: Vec<Image>,
    /// The last frame's blobs, per view.
    blobs: Vec<Vec<Blob>>,
    /// Sub-frame accumulator for motion blur.
    accumulator: Vec<Vec<u32>>,
    /// The GPU extraction, when the scenario allows it.
    moments: Option<GpuMoments>,
    /// Frames (index mod n = 0) whose images an output wants.
    images_every: Option<usize>,
    /// Whether this frame's images were read back.
    have_images: bool,
}

impl Rendered {
    /// Sets up the GPU (adapter, pipelines, targets for 2m views).
    pub fn new(scenario: &Scenario) -> Result<Self> {
        crate::render::check_distinct_colours(scenario)?;
        let ctx = GpuContext::new()?;
        let intr = &scenario.intrinsics;
        let views = 2 * scenario.followers.len();
        let options = RenderOptions {
            msaa: scenario.render.measure_msaa,
            ..scenario.render
        };
        let renderer = Renderer::new(&ctx, intr.width, intr.height, views, &options)?;
        let palette = marker_palette(scenario.robot_count());
        let workers = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, views);
        let mut pixel_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        pixel_rng.set_stream(3);
        let mut jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        jitter_rng.set_stream(1);
        let extractors: Vec<Extractor> = (0..workers)
            .map(|_| Extractor::new(ExtractorParams::default(), palette.clone()))
            .collect();
        // Image noise and motion blur act on host images: those runs read
        // every image back whatever the setting.
        let on_gpu = match scenario.render.extract {
            Extraction::Gpu => true,
            Extraction::Cpu => false,
            Extraction::Auto => ctx.info.device_type != wgpu::DeviceType::Cpu,
        };
        let moments = if on_gpu && !scenario.noise.touches_pixels() {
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
            pixel_rng,
            jitter_rng,
            frames: 0,
            images: Vec::new(),
            blobs: Vec::new(),
            accumulator: Vec::new(),
            moments,
            images_every: None,
            have_images: true,
        })
    }

    /// Outputs will want the images of every n-th frame (from the first):
    /// the GPU extraction reads those back too.
    pub fn keep_images_every(&mut self, n: usize) {
        self.images_every = Some(n.max(1));
    }

    /// The last frame's images (F1 left, F1 right, …) as measured; empty
    /// when the GPU extraction did not need them and no output asked.
    pub fn images(&self) -> &[Image] {
        if !self.have_images {
            &[]
        } else if self.images.is_empty() {
            self.renderer.last_images()
        } else {
            &self.images
        }
    }

    /// The last frame's blobs, per view.
    pub fn blobs(&self) -> &[Vec<Blob>] {
        &self.blobs
    }

    /// Renders the frame, averaging sub-frames over the exposure.
    fn render_views(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> Result<()> {
        let noise = &scenario.noise;
        let subframes = if noise.exposure_s > 0.0 {
            noise.blur_subframes.max(1)
        } else {
            1
        };
        if subframes == 1 {
            let (scene, specs) = stereo_frame(scenario, world);
            let images = self.renderer.render(&self.ctx, &scene, &specs)?;
            if noise.pixel_sigma > 0.0 || noise.full_well > 0.0 {
                copy_images(&mut self.images, images);
            } else {
                self.images.clear();
            }
            return Ok(());
        }
        for k in 0..subframes {
            // Sub-frame k at t − δ: followers stepped back along q̇, leaders
            // on their trajectories; the cameras move with the followers.
            let delta = noise.exposure_s * (subframes - 1 - k) as f64 / (subframes - 1) as f64;
            let shifted = shifted_world(scenario, world, delta);
            let (scene, specs) = stereo_frame(scenario, &shifted);
            let images = self.renderer.render(&self.ctx, &scene, &specs)?;
            if k == 0 {
                copy_images(&mut self.images, images);
                self.accumulator.resize_with(images.len(), Vec::new);
                for (acc, img) in self.accumulator.iter_mut().zip(images) {
                    acc.clear();
                    acc.extend(img.rgba.iter().map(|&v| v as u32));
                }
            } else {
                for (acc, img) in self.accumulator.iter_mut().zip(images) {
                    for (a, &v) in acc.iter_mut().zip(&img.rgba) {
                        *a += v as u32;
                    }
                }
            }
        }
        let n = subframes;
        for (img, acc) in self.images.iter_mut().zip(&self.accumulator) {
            for (v, &a) in img.rgba.iter_mut().zip(acc) {
                *v = ((a + n / 2) / n) as u8;
            }
        }
        Ok(())
    }
}

impl Rendered {
    /// The GPU path: draw, reduce every view to moments, read back the
    /// images only where an output wants them this frame or a view's
    /// moments cannot settle its blobs (then the CPU extractor decides
    /// that view).
    fn extract_on_gpu(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> Result<()> {
        let (scene, specs) = stereo_frame(scenario, world);
        self.renderer.draw(&self.ctx, &scene, &specs)?;
        let moments = self
            .moments
            .as_mut()
            .expect("the GPU path has moments")
            .measure(&self.ctx, specs.len())?;
        let intr = scenario.intrinsics;
        let min_pixels = self.extractors[0].params().min_pixels;
        let from_moments: Vec<Option<Vec<Blob>>> = moments
            .iter()
            .map(|m| blobs_from_moments(m, min_pixels, &intr).ok())
            .collect();
        let wanted = self.images_every.is_some_and(|n| self.frames.is_multiple_of(n));
        self.have_images = wanted || from_moments.iter().any(Option::is_none);
        self.images.clear();
        let images: &[Image] = if self.have_images {
            self.renderer.read_back_images(&self.ctx, specs.len())?
        } else {
            &[]
        };
        let extractor = &mut self.extractors[0];
        self.blobs = from_moments
            .into_iter()
            .enumerate()
            .map(|(k, blobs)| blobs.unwrap_or_else(|| extractor.extract(&images[k].view(), &intr)))
            .collect();
        Ok(())
    }

    /// Stereo matching of the last frame's blobs, with the ground truth of
    /// every loss.
    fn matched(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> MeasurementSet {
        let noise = scenario.noise;
        let intr = scenario.intrinsics;
        let stereo = scenario.controller_stereo();
        let r = scenario.marker.radius;
        let followers = (0..scenario.followers.len())
            .map(|i| {
                let find = |view: usize, j: usize| self.blobs[view].iter().find(|b| b.robot == j);
                scenario
                    .graph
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
                        let ground_truth = observation.is_err().then(|| loss_cause(scenario, world, i, j));
                        NeighbourMeasurement {
                            robot: j,
                            observation,
                            velocity_cam: None,
                            ground_truth,
                        }
                    })
                    .collect()
            })
            .collect();
        MeasurementSet {
            t: world.t,
            followers,
            cameras: world.cameras.clone(),
        }
    }
}

/// Copies rendered images into reused host buffers.
fn copy_images(dst: &mut Vec<Image>, src: &[Image]) {
    if dst.len() != src.len() || dst.iter().zip(src).any(|(d, s)| d.rgba.len() != s.rgba.len()) {
        *dst = src.to_vec();
    } else {
        for (d, s) in dst.iter_mut().zip(src) {
            d.rgba.copy_from_slice(&s.rgba);
        }
    }
}

/// The world `delta` seconds earlier, to first order for the followers.
fn shifted_world(scenario: &Scenario, world: &WorldSnapshot, delta: f64) -> WorldSnapshot {
    let m = scenario.followers.len();
    let t = world.t - delta;
    let followers: Vec<(Vector2<f64>, Vector2<f64>)> = world.robots[..m]
        .iter()
        .map(|r| (r.q - r.qdot * delta, r.qdot))
        .collect();
    let leader_q: Vec<Vector2<f64>> = scenario
        .leaders
        .iter()
        .zip(&world.robots[m..])
        .map(|(l, r)| l.trajectory.joint_angles(&scenario.arm, t).unwrap_or(r.q))
        .collect();
    WorldSnapshot::new(scenario, t, &followers, &leader_q)
}

impl Measurement for Rendered {
    fn name(&self) -> &'static str {
        "rendered"
    }

    fn measure(&mut self, scenario: &Scenario, world: &WorldSnapshot) -> Result<MeasurementSet> {
        if scenario.inject_gpu_loss_at.is_some_and(|at| world.t >= at) {
            self.ctx.device.destroy();
        }
        if self.moments.is_some() {
            self.extract_on_gpu(scenario, world)?;
            self.frames += 1;
            return Ok(self.matched(scenario, world));
        }
        self.render_views(scenario, world)?;
        self.have_images = true;
        self.frames += 1;
        let noise = scenario.noise;
        if noise.pixel_sigma > 0.0 || noise.full_well > 0.0 {
            for img in &mut self.images {
                self.noise
                    .apply(&mut img.rgba, noise.pixel_sigma, noise.full_well, &mut self.pixel_rng);
            }
        }
        let intr = scenario.intrinsics;
        let images: &[Image] = if self.images.is_empty() {
            self.renderer.last_images()
        } else {
            &self.images
        };
        // Views split over the workers, one extractor each.
        let per = images.len().div_ceil(self.extractors.len());
        let mut blobs: Vec<Vec<Blob>> = vec![Vec::new(); images.len()];
        std::thread::scope(|scope| {
            for ((ex, imgs), out) in self
                .extractors
                .iter_mut()
                .zip(images.chunks(per))
                .zip(blobs.chunks_mut(per))
            {
                scope.spawn(move || {
                    for (img, o) in imgs.iter().zip(out) {
                        *o = ex.extract(&img.view(), &intr);
                    }
                });
            }
        });
        self.blobs = blobs;
        Ok(self.matched(scenario, world))
    }

    fn adapter(&self) -> Option<AdapterInfo> {
        Some(self.ctx.adapter_info())
    }

    fn frames_rendered(&self) -> usize {
        self.frames
    }

    fn images(&self) -> &[Image] {
        Rendered::images(self)
    }
}

/// What the true scene says about follower i not measuring robot j: out of
/// view if j's image ellipse is not inside both images, occluded if a
/// nearer marker's ellipse overlaps it, else unexplained.
pub fn loss_cause(scenario: &Scenario, world: &WorldSnapshot, i: usize, j: usize) -> LossCause {
    let intr = &scenario.intrinsics;
    let r = scenario.marker.radius;
    let left = world.cameras[i];
    for pose in [left, left.right_of(scenario.mount.baseline)] {
        let xj = pose.to_camera(&world.robots[j].marker);
        let Some(ej) = sphere_image(intr, &xj, r) else {
            return LossCause::OutOfView;
        };
        let reach = ej.semi_major + 1.0;
        let [u, v] = ej.centre;
        if u - reach < 0.0
            || v - reach < 0.0
            || u + reach > intr.width as f64 - 1.0
            || v + reach > intr.height as f64 - 1.0
        {
            return LossCause::OutOfView;
        }
        for (k, other) in world.robots.iter().enumerate() {
            if k == j {
                continue;
            }
            let xk = pose.to_camera(&other.marker);
            if xk.norm() >= xj.norm() {
                continue;
            }
            if let Some(ek) = sphere_image(intr, &xk, r) {
                let d = ((ek.centre[0] - u).powi(2) + (ek.centre[1] - v).powi(2)).sqrt();
                if d < ej.semi_major + ek.semi_major + 1.0 {
                    return LossCause::Occluded { by: k };
                }
            }
        }
    }
    LossCause::Unexplained
}
