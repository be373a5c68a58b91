//! `stereoservo bench`: the throughput figures of docs/design.md §11 for this
//! machine and adapter, each measured the way a run uses it.
//!
//! - rendering: the `paper` scene at t = 5 s, all 8 views in one
//!   submission at the measurement's sample count (`[render]
//!   measure_msaa`), with and without the readback of the images;
//! - extraction: the CPU extractor on those rendered 640 × 640 views, one
//!   thread (the figure to hold against OpenCV's threshold +
//!   connectedComponentsWithStats, about 2.7 ms per frame on one core);
//! - the analytic closed loop of `paper` (follower control steps per
//!   second, no outputs);
//! - the rendered closed loops of `paper` (8 views per frame) and `large`
//!   (32 views) at 100 Hz, no outputs, for a few simulated seconds: the
//!   real-time factor; and `paper` with one frame of latency, pipelined
//!   (frame k + 1 drawn while frame k is extracted) and not.

use std::sync::Arc;
use std::time::Instant;

use crate::error::Result;
use crate::render::moments::GpuMoments;
use crate::render::scene::marker_palette;
use crate::render::{GpuContext, Renderer, stereo_frame};
use crate::rendered::{Rendered, adapter_info};
use crate::scenario::{Override, RenderOptions, Scenario};
use crate::sim::{self, AdapterInfo, Analytic, Discard};
use crate::vision::extract::{Extractor, ExtractorParams};

/// How long each figure is measured for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchParams {
    /// Frames (of 8 views) rendered for each rendering figure. Default 60.
    pub render_frames: usize,
    /// Simulated seconds of the analytic `paper` run. Default 20.
    pub analytic_seconds: f64,
    /// Simulated seconds of each rendered closed loop. Default 2.
    pub rendered_seconds: f64,
}

impl Default for BenchParams {
    fn default() -> Self {
        Self {
            render_frames: 60,
            analytic_seconds: 20.0,
            rendered_seconds: 2.0,
        }
    }
}

/// Every figure `bench` prints (the keys of `bench --json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchReport {
    pub adapter: AdapterInfo,
    /// Views rendered per second, readback of the images included.
    pub views_per_s: f64,
    /// Views rendered per second, the GPU waited for but nothing read back.
    pub views_per_s_no_readback: f64,
    /// Samples per pixel the two figures above were measured at.
    pub render_msaa: u32,
    /// Pixels of each view, width × height.
    pub view_size: [u32; 2],
    /// CPU extractor, one thread, ms per 640 × 640 view.
    pub extract_cpu_ms_per_view: f64,
    /// GPU extractor (`shaders/moments.wgsl`, both passes and their two
    /// small readbacks), ms per view, the images already rendered.
    pub extract_gpu_ms_per_view: f64,
    /// Analytic `paper` closed loop, follower control steps per second.
    pub analytic_follower_steps_per_s: f64,
    /// Simulated seconds per wall second, `paper` rendered at 100 Hz.
    pub realtime_factor_paper_rendered: f64,
    /// Simulated seconds per wall second, `large` rendered at 100 Hz.
    pub realtime_factor_large_rendered: f64,
    /// Wall time per rendered view for everything (render, extraction,
    /// control), ms: `paper` and `large`, to compare their growth with
    /// the number of views.
    pub ms_per_view_paper_rendered: f64,
    pub ms_per_view_large_rendered: f64,
    /// Simulated seconds per wall second, `paper` rendered with
    /// `latency_frames = 1`, pipelined (`[render] pipelined`, the default)
    /// and not: what the overlap of drawing and extraction buys.
    pub realtime_factor_paper_latency1_pipelined: f64,
    pub realtime_factor_paper_latency1_unpipelined: f64,
    /// Simulated seconds of each rendered closed loop.
    pub rendered_seconds: f64,
    /// Peak resident memory of the process over the benchmark, MiB.
    pub peak_rss_mb: Option<f64>,
}

/// Runs every benchmark; `progress` hears what is being measured.
pub fn run_bench(params: &BenchParams, progress: &dyn Fn(&str)) -> Result<BenchReport> {
    let paper = Scenario::paper();
    let large = Scenario::from_builtin("large")?;
    let ctx = GpuContext::new()?;
    let adapter = adapter_info(&ctx);

    progress("rendering the paper scene (8 views per submission)");
    let world = sim::world_at(&paper, 5.0)?;
    let (scene, views) = stereo_frame(&paper, &world);
    let options = RenderOptions {
        msaa: paper.render().measure_msaa,
        ..*paper.render()
    };
    let intr = *paper.intrinsics();
    let mut renderer = Renderer::new(&ctx, intr.width, intr.height, views.len(), &options)?;
    let (frames, n) = (params.render_frames, views.len());
    let views_per_s = 1e3 / ms_per_view(frames, n, || renderer.render(&ctx, &scene, &views).map(drop))?;
    let views_per_s_no_readback =
        1e3 / ms_per_view(frames, n, || renderer.render_without_readback(&ctx, &scene, &views))?;

    progress("CPU feature extraction (one thread)");
    let images = renderer.render(&ctx, &scene, &views)?.to_vec();
    let mut extractor = Extractor::new(ExtractorParams::default(), marker_palette(paper.robot_count()));
    let mut blobs = 0usize;
    let extract_cpu_ms_per_view = ms_per_view(frames, n, || {
        blobs += images
            .iter()
            .map(|img| extractor.extract(&img.view(), &intr).len())
            .sum::<usize>();
        Ok(())
    })?;
    assert!(blobs > 0, "the paper views show markers");

    progress("GPU feature extraction (moments)");
    let mut moments = GpuMoments::new(&ctx, &renderer, &extractor)?;
    let extract_gpu_ms_per_view = ms_per_view(frames, n, || moments.measure(&ctx, n).map(drop))?;
    // Each closed loop below opens its context as a run does, with no GPU
    // object of the figures above alive (their contexts held ~25 MB more
    // at the peak when shared).
    drop(moments);
    drop(renderer);
    drop(ctx);

    progress("analytic closed loop (paper)");
    let sc = paper.with_overrides(&[Override::flag(
        "--analytic-seconds",
        "duration",
        params.analytic_seconds,
    )])?;
    let report = sim::run(&sc, &mut Analytic::new(sc.seed()), &mut Discard)?;
    let analytic_follower_steps_per_s =
        (report.timing.control_steps * sc.followers().len()) as f64 / report.timing.wall_s.max(1e-9);

    let rendered = |scenario: &Scenario| -> Result<(f64, f64)> {
        progress(&format!("rendered closed loop ({})", scenario.name()));
        let sc = scenario.with_overrides(&[Override::flag(
            "--rendered-seconds",
            "duration",
            params.rendered_seconds,
        )])?;
        let mut m = Rendered::new(Arc::new(GpuContext::new()?), &sc)?;
        let report = sim::run(&sc, &mut m, &mut Discard)?;
        let views = (report.timing.frames_rendered * 2 * sc.followers().len()) as f64;
        Ok((
            report.timing.realtime_factor,
            report.timing.wall_s * 1e3 / views.max(1.0),
        ))
    };
    let (realtime_factor_paper_rendered, ms_per_view_paper_rendered) = rendered(&paper)?;
    let (realtime_factor_large_rendered, ms_per_view_large_rendered) = rendered(&large)?;
    let latency1 = |pipelined: bool| {
        let name = format!(
            "paper, latency_frames = 1, {}",
            if pipelined { "pipelined" } else { "unpipelined" }
        );
        paper.with_overrides(&[
            Override::set("noise.latency_frames", 1),
            Override::set("render.pipelined", pipelined),
            Override::set("name", name),
        ])
    };
    let (realtime_factor_paper_latency1_pipelined, _) = rendered(&latency1(true)?)?;
    let (realtime_factor_paper_latency1_unpipelined, _) = rendered(&latency1(false)?)?;

    Ok(BenchReport {
        adapter,
        views_per_s,
        views_per_s_no_readback,
        render_msaa: options.msaa,
        view_size: [intr.width, intr.height],
        extract_cpu_ms_per_view,
        extract_gpu_ms_per_view,
        analytic_follower_steps_per_s,
        realtime_factor_paper_rendered,
        realtime_factor_large_rendered,
        ms_per_view_paper_rendered,
        ms_per_view_large_rendered,
        realtime_factor_paper_latency1_pipelined,
        realtime_factor_paper_latency1_unpipelined,
        rendered_seconds: params.rendered_seconds,
        peak_rss_mb: crate::record::memory::memory_use().map(|m| m.peak_rss_mb),
    })
}

/// Wall ms per view of `frames` calls of `frame`, each over `views` views,
/// after one call to warm up.
fn ms_per_view(frames: usize, views: usize, mut frame: impl FnMut() -> Result<()>) -> Result<f64> {
    frame()?;
    let started = Instant::now();
    for _ in 0..frames {
        frame()?;
    }
    Ok(started.elapsed().as_secs_f64() * 1e3 / (frames * views) as f64)
}

impl BenchReport {
    /// The report as `bench --json` prints it: every field, and the
    /// extraction figures also under their first names,
    /// `extract_cpu_ms_per_frame` and `extract_gpu_ms_per_frame` (a
    /// "frame" there is one 640 × 640 image, i.e. a view), which scripts of
    /// the first release read.
    pub fn to_json(&self) -> serde_json::Value {
        let mut json = serde_json::to_value(self).expect("plain numbers serialise");
        json["extract_cpu_ms_per_frame"] = self.extract_cpu_ms_per_view.into();
        json["extract_gpu_ms_per_frame"] = self.extract_gpu_ms_per_view.into();
        json
    }

    /// The report as the terminal shows it.
    pub fn to_text(&self) -> String {
        format!(
            "adapter: {} ({})\n\
             rendering, {}×{} views, {} per submission, MSAA ×{}:\n\
             \x20 {:.0} views/s with readback ({:.3} ms per view), {:.0} views/s without ({:.3} ms)\n\
             feature extraction: CPU {:.3} ms per view (one thread); GPU {:.3} ms per view (moments only)\n\
             analytic closed loop (paper): {:.3e} follower control steps/s\n\
             rendered closed loop, 100 Hz, {} s simulated, no outputs:\n\
             \x20 paper (8 views/frame):  {:.3}× real time, {:.3} ms per view for everything\n\
             \x20 large (32 views/frame): {:.3}× real time, {:.3} ms per view for everything\n\
             \x20 paper, latency_frames = 1: {:.3}× real time pipelined, {:.3}× unpipelined\n\
             peak memory: {}",
            self.adapter.name,
            self.adapter.backend,
            self.view_size[0],
            self.view_size[1],
            8,
            self.render_msaa,
            self.views_per_s,
            1e3 / self.views_per_s,
            self.views_per_s_no_readback,
            1e3 / self.views_per_s_no_readback,
            self.extract_cpu_ms_per_view,
            self.extract_gpu_ms_per_view,
            self.analytic_follower_steps_per_s,
            self.rendered_seconds,
            self.realtime_factor_paper_rendered,
            self.ms_per_view_paper_rendered,
            self.realtime_factor_large_rendered,
            self.ms_per_view_large_rendered,
            self.realtime_factor_paper_latency1_pipelined,
            self.realtime_factor_paper_latency1_unpipelined,
            self.peak_rss_mb.map_or("unknown".into(), |m| format!("{m:.1} MB")),
        )
    }
}
