//! The extraction path: where a frame's blobs are found. On the CPU the
//! extractors (one per worker thread) label the windows read back. On the
//! GPU the moments shader sums each window's pixels per marker colour
//! while the targets still hold the frame, and the windows are read back
//! only for the frames an output keeps and for the robots whose moments
//! cannot settle them (a component not compact, a noisy ring); the CPU
//! extractor settles those from the pixels around their component alone,
//! so that a view rendered as windows gives the blobs the whole view does.
//!
//! `[render] extract` chooses; `auto` takes the GPU unless the adapter is
//! a CPU one or the images go through a lens. Image noise and motion blur
//! alter host copies of the pixels, so with either the extraction is the
//! CPU's whatever the setting.

use std::sync::Arc;

use crate::error::Result;
use crate::render::moments::{GpuMoments, MomentBlobs, blob_from_moments, blobs_from_moments, moments_in_box};
use crate::render::scene::marker_palette;
use crate::render::{GpuContext, Renderer};
use crate::scenario::{Extraction, Scenario};
use crate::vision::camera::Intrinsics;
use crate::vision::extract::{Extracted, Extractor, ExtractorParams, refine_window};
use crate::vision::image::{Rect, ViewRgba};
use crate::vision::undistort::{UndistortMap, rig_maps};

/// The extractors, and the GPU extraction where the run uses it.
pub(super) struct BlobExtraction {
    /// One extractor (scratch buffers) per worker thread.
    extractors: Vec<Extractor>,
    /// The cameras as the extractor and the matcher believe them.
    vision: VisionCalibration,
    /// The GPU extraction, when the scenario allows it.
    moments: Option<GpuMoments>,
}

impl BlobExtraction {
    /// The extraction of `renderer`'s views for the scenario.
    pub(super) fn new(ctx: &GpuContext, renderer: &Renderer, scenario: &Scenario) -> Result<Self> {
        let views = 2 * scenario.followers().len();
        let workers = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, views);
        let palette = marker_palette(scenario.robot_count());
        let extractors: Vec<Extractor> = (0..workers)
            .map(|_| Extractor::new(ExtractorParams::default(), palette.clone()))
            .collect();
        let on_gpu = match scenario.render().extract {
            Extraction::Gpu => true,
            Extraction::Cpu => false,
            // Moments are image-plane sums: through a lens, the CPU.
            Extraction::Auto => ctx.info.device_type != wgpu::DeviceType::Cpu && !scenario.uses_lens_model(),
        };
        // Image noise and motion blur act on host images: those runs read
        // every image back whatever the setting.
        let moments = if on_gpu && !scenario.noise().touches_pixels() {
            Some(GpuMoments::new(ctx, renderer, &extractors[0])?)
        } else {
            None
        };
        Ok(Self {
            extractors,
            vision: VisionCalibration::new(scenario),
            moments,
        })
    }

    /// Whether the blobs come from the GPU moments.
    pub(super) fn on_gpu(&self) -> bool {
        self.moments.is_some()
    }

    /// The intrinsics the vision side believes the cameras have.
    pub(super) fn believed(&self) -> &Intrinsics {
        &self.vision.intr
    }

    /// The GPU moments over the rendered `windows` of every view as the
    /// blobs they settle.
    pub(super) fn measure_moments(&mut self, ctx: &GpuContext, windows: &[Vec<Rect>]) -> Result<Vec<MomentBlobs>> {
        // The believed intrinsics, as the CPU path's (f̂, ĉ): the blobs'
        // sphere-bias correction is the follower's computation.
        let intr = self.vision.intr;
        let min_pixels = self.extractors[0].params().min_pixels;
        let moments = self.moments.as_mut().expect("the GPU extraction runs");
        Ok(moments
            .measure_windows(ctx, windows)?
            .iter()
            .map(|m| blobs_from_moments(m, min_pixels, &intr))
            .collect())
    }

    /// The blobs of every view's windows, found on the CPU, the views
    /// split over the workers (one extractor each).
    pub(super) fn extract(&mut self, views: &[ViewRgba<'_>]) -> Vec<Extracted> {
        let per = views.len().div_ceil(self.extractors.len()).max(1);
        let mut out: Vec<Extracted> = vec![
            Extracted {
                blobs: Vec::new(),
                cut: Vec::new(),
            };
            views.len()
        ];
        let vision = &self.vision;
        std::thread::scope(|scope| {
            for (chunk, ((ex, imgs), out)) in self
                .extractors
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

    /// Every view's blobs from its moments (`moments`, over the rendered
    /// `windows`), the robots they leave to the CPU settled from the read
    /// back `views` (`None`: the moments left none, nor were the windows
    /// read back).
    pub(super) fn settle(
        &mut self,
        moments: &[MomentBlobs],
        views: Option<&[ViewRgba<'_>]>,
        windows: &[Vec<Rect>],
        intr: &Intrinsics,
    ) -> Vec<Extracted> {
        let Some(views) = views else {
            return moments
                .iter()
                .zip(windows)
                .map(|(m, windows)| moments_extracted(m, None, windows, intr))
                .collect();
        };
        let extractor = &mut self.extractors[0];
        moments
            .iter()
            .zip(views)
            .zip(windows)
            .map(|((m, view), windows)| {
                let cpu = (!m.needs_cpu.is_empty()).then(|| cpu_settled(extractor, view, m, intr));
                moments_extracted(m, cpu, windows, intr)
            })
            .collect()
    }
}

/// What the vision side believes of the cameras: the intrinsics (the
/// principal point may be off) and, where a lens or a calibration error
/// makes the image differ from the pinhole one, each camera's believed
/// lens tabulated over the image (left, right).
struct VisionCalibration {
    /// The believed intrinsics.
    intr: Intrinsics,
    /// The believed lenses, left and right (`None`: pinhole).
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
