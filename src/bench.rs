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
//! - rendering and extraction as region-of-interest tracking does once it
//!   follows every marker: the windows around the t = 5 s blobs;
//! - the rendered closed loops of `paper` (8 views per frame) and `large`
//!   (32 views) at 100 Hz, no outputs, for a few simulated seconds, with
//!   `[render] roi` on and off (medians of runs alternating the two): the
//!   real-time factor and the share of views rendered whole; and `paper`
//!   with one frame of latency, pipelined (frame k + 1 drawn while frame k
//!   is extracted) and not;
//! - the same rendering, windows and `paper` closed loop read by a 30 µs
//!   rolling shutter ([`ROLLING_LINE_TIME_S`]), the closed loop alternated
//!   with the global shutter's.

use std::sync::Arc;
use std::time::Instant;

use crate::error::Result;
use crate::render::moments::GpuMoments;
use crate::render::scene::marker_palette;
use crate::render::{GpuContext, Renderer, stereo_frame};
use crate::rendered::{Rendered, adapter_info, still_windows};
use crate::scenario::{Override, RenderOptions, Scenario};
use crate::sim::{self, AdapterInfo, Analytic, Discard};
use crate::vision::extract::{Extractor, ExtractorParams};
use crate::vision::image::{Rect, ViewWindows};

/// The line time of the rolling-shutter figures, s: a 640-row sensor read
/// in 19 ms.
pub const ROLLING_LINE_TIME_S: f64 = 30e-6;

/// How long each figure is measured for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchParams {
    /// Frames (of 8 views) rendered for each rendering figure. Default 60.
    pub render_frames: usize,
    /// Simulated seconds of the analytic `paper` run. Default 20.
    pub analytic_seconds: f64,
    /// Simulated seconds of each rendered closed loop. Default 2.
    pub rendered_seconds: f64,
    /// Runs of each rendered closed loop, with `[render] roi` on and off
    /// alternating; the figures are their medians. Default 5.
    pub rendered_repeats: usize,
}

impl Default for BenchParams {
    fn default() -> Self {
        Self {
            render_frames: 60,
            analytic_seconds: 20.0,
            rendered_seconds: 2.0,
            rendered_repeats: 5,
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
    /// Views rendered per second as the windows region-of-interest
    /// tracking renders around markers that stand still
    /// (`rendered::still_windows`), readback of the windows included.
    pub views_per_s_roi: f64,
    /// The same windows rendered, the GPU waited for but nothing read back.
    pub views_per_s_roi_no_readback: f64,
    /// The same four, read by a rolling shutter ([`ROLLING_LINE_TIME_S`]).
    pub views_per_s_rolling: f64,
    pub views_per_s_rolling_no_readback: f64,
    pub views_per_s_roi_rolling: f64,
    pub views_per_s_roi_rolling_no_readback: f64,
    /// Samples per pixel the figures above were measured at.
    pub render_msaa: u32,
    /// Pixels of each view, width × height.
    pub view_size: [u32; 2],
    /// CPU extractor, one thread, ms per 640 × 640 view.
    pub extract_cpu_ms_per_view: f64,
    /// CPU extractor, one thread, ms per view over those windows.
    pub extract_cpu_ms_per_view_roi: f64,
    /// GPU extractor (`shaders/moments.wgsl`, both passes and their two
    /// small readbacks), ms per view, the images already rendered.
    pub extract_gpu_ms_per_view: f64,
    /// Analytic `paper` closed loop, follower control steps per second.
    pub analytic_follower_steps_per_s: f64,
    /// Simulated seconds per wall second, `paper` rendered at 100 Hz, with
    /// region-of-interest tracking (`[render] roi`, the default) and
    /// without.
    pub realtime_factor_paper_rendered: f64,
    pub realtime_factor_paper_rendered_no_roi: f64,
    /// Simulated seconds per wall second, `large` rendered at 100 Hz, with
    /// and without region-of-interest tracking.
    pub realtime_factor_large_rendered: f64,
    pub realtime_factor_large_rendered_no_roi: f64,
    /// Wall time per rendered view for everything (render, extraction,
    /// control), ms: `paper` and `large`, with and without region of
    /// interest, to compare their growth with the number of views.
    pub ms_per_view_paper_rendered: f64,
    pub ms_per_view_paper_rendered_no_roi: f64,
    pub ms_per_view_large_rendered: f64,
    pub ms_per_view_large_rendered_no_roi: f64,
    /// `paper` rendered with region of interest read by a rolling shutter
    /// ([`ROLLING_LINE_TIME_S`]), its runs alternated with the global
    /// shutter's above.
    pub realtime_factor_paper_rendered_rolling: f64,
    pub ms_per_view_paper_rendered_rolling: f64,
    /// Share of the views region-of-interest tracking rendered whole
    /// (planned, or fallen back to), `paper` and `large`.
    pub roi_full_view_fraction_paper: f64,
    pub roi_full_view_fraction_large: f64,
    /// Of those whole views, the share rendered as windows around every
    /// marker the scene draws (`RoiCounts::full_views_as_windows`), `paper`
    /// and `large`.
    pub roi_full_as_windows_fraction_paper: f64,
    pub roi_full_as_windows_fraction_large: f64,
    /// Simulated seconds per wall second, `paper` rendered with
    /// `latency_frames = 1`, pipelined (`[render] pipelined`, the default)
    /// and not: what the overlap of drawing and extraction buys.
    pub realtime_factor_paper_latency1_pipelined: f64,
    pub realtime_factor_paper_latency1_unpipelined: f64,
    /// Simulated seconds of each rendered closed loop, and how many runs
    /// of each the medians are of.
    pub rendered_seconds: f64,
    pub rendered_repeats: usize,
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

    progress("rendering the paper scene read by a rolling shutter");
    let rolling = paper.with_overrides(&[Override::set("camera.line_time_s", ROLLING_LINE_TIME_S)])?;
    let (rolling_scene, rolling_views) = stereo_frame(&rolling, &world);
    let views_per_s_rolling = 1e3
        / ms_per_view(frames, n, || {
            renderer.render(&ctx, &rolling_scene, &rolling_views).map(drop)
        })?;
    let views_per_s_rolling_no_readback = 1e3
        / ms_per_view(frames, n, || {
            renderer.render_without_readback(&ctx, &rolling_scene, &rolling_views)
        })?;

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

    progress("rendering and extracting windows (region of interest)");
    let window_blobs: Vec<Vec<crate::vision::extract::Blob>> =
        images.iter().map(|img| extractor.extract(&img.view(), &intr)).collect();
    let windows: Vec<Vec<Rect>> = window_blobs
        .iter()
        .map(|b| still_windows(b, intr.width, intr.height))
        .collect();
    // As the loop draws them.
    let fidelity = crate::rendered::window_fidelity(&paper);
    // Views per second of `scene` drawn as those windows, with the
    // windows' readback and without.
    let mut windows_per_s = |sc: &Scenario, scene: &crate::render::Scene, views: &[crate::render::ViewSpec]| {
        let fidelity = crate::rendered::window_fidelity(sc);
        let with = 1e3
            / ms_per_view(frames, n, || {
                renderer.draw_windows(&ctx, scene, views, &windows, fidelity)?;
                renderer.start_readback(&ctx, n);
                renderer.finish_window_readback(&ctx, |_| ())
            })?;
        let without = 1e3
            / ms_per_view(frames, n, || {
                renderer.draw_windows(&ctx, scene, views, &windows, fidelity)?;
                ctx.wait(None)
            })?;
        Ok::<_, crate::error::Error>((with, without))
    };
    let (views_per_s_roi, views_per_s_roi_no_readback) = windows_per_s(&paper, &scene, &views)?;
    let (views_per_s_roi_rolling, views_per_s_roi_rolling_no_readback) =
        windows_per_s(&rolling, &rolling_scene, &rolling_views)?;
    renderer.draw_windows(&ctx, &scene, &views, &windows, fidelity)?;
    renderer.start_readback(&ctx, n);
    let owned: Vec<ViewWindows> =
        renderer.finish_window_readback(&ctx, |views| views.iter().map(ViewWindows::of).collect())?;
    let extract_cpu_ms_per_view_roi = ms_per_view(frames, n, || {
        for (w, whole) in owned.iter().zip(&window_blobs) {
            let got = extractor.extract_view(&w.view(), &intr);
            assert_eq!(&got.blobs, whole, "windows give the whole view's blobs");
        }
        Ok(())
    })?;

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

    // One rendered closed loop.
    let rendered = |scenario: &Scenario| -> Result<LoopFigures> {
        progress(&format!("rendered closed loop ({})", scenario.name()));
        let sc = scenario.with_overrides(&[Override::flag(
            "--rendered-seconds",
            "duration",
            params.rendered_seconds,
        )])?;
        let mut m = Rendered::new(Arc::new(GpuContext::new()?), &sc)?;
        let report = sim::run(&sc, &mut m, &mut Discard)?;
        let views = (report.timing.frames_rendered * 2 * sc.followers().len()) as f64;
        Ok(LoopFigures {
            realtime_factor: report.timing.realtime_factor,
            ms_per_view: report.timing.wall_s * 1e3 / views.max(1.0),
            full_view_fraction: report.roi.map_or(1.0, |r| r.full_view_fraction()),
            full_as_windows_fraction: report.roi.map_or(0.0, |r| r.full_as_windows_fraction()),
        })
    };
    // Medians of runs alternating the scenarios (roi on and off, and for
    // `paper` the rolling shutter), so that a slow spell of the machine
    // falls on each.
    let alternating = |scenarios: &[Scenario]| -> Result<Vec<LoopFigures>> {
        let mut runs: Vec<Vec<LoopFigures>> = scenarios.iter().map(|_| Vec::new()).collect();
        for _ in 0..params.rendered_repeats.max(1) {
            for (sc, runs) in scenarios.iter().zip(&mut runs) {
                runs.push(rendered(sc)?);
            }
        }
        // Each figure's own median.
        let median = |runs: &[LoopFigures]| {
            let of = |f: fn(&LoopFigures) -> f64| {
                let mut v: Vec<f64> = runs.iter().map(f).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            LoopFigures {
                realtime_factor: of(|r| r.realtime_factor),
                ms_per_view: of(|r| r.ms_per_view),
                full_view_fraction: of(|r| r.full_view_fraction),
                full_as_windows_fraction: of(|r| r.full_as_windows_fraction),
            }
        };
        Ok(runs.iter().map(|r| median(r)).collect())
    };
    let no_roi = |sc: &Scenario| sc.with_overrides(&[Override::set("render.roi", false)]);
    let [paper_roi, paper_whole, paper_rolling]: [LoopFigures; 3] = alternating(&[
        paper.clone(),
        no_roi(&paper)?,
        rolling.with_overrides(&[Override::set("name", "paper, 30 µs rolling shutter")])?,
    ])?
    .try_into()
    .unwrap_or_else(|_| unreachable!("three scenarios give three figures"));
    let [large_roi, large_whole]: [LoopFigures; 2] = alternating(&[large.clone(), no_roi(&large)?])?
        .try_into()
        .unwrap_or_else(|_| unreachable!("two scenarios give two figures"));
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
    let realtime_factor_paper_latency1_pipelined = rendered(&latency1(true)?)?.realtime_factor;
    let realtime_factor_paper_latency1_unpipelined = rendered(&latency1(false)?)?.realtime_factor;

    Ok(BenchReport {
        adapter,
        views_per_s,
        views_per_s_no_readback,
        views_per_s_roi,
        views_per_s_roi_no_readback,
        views_per_s_rolling,
        views_per_s_rolling_no_readback,
        views_per_s_roi_rolling,
        views_per_s_roi_rolling_no_readback,
        render_msaa: options.msaa,
        view_size: [intr.width, intr.height],
        extract_cpu_ms_per_view,
        extract_cpu_ms_per_view_roi,
        extract_gpu_ms_per_view,
        analytic_follower_steps_per_s,
        realtime_factor_paper_rendered: paper_roi.realtime_factor,
        realtime_factor_paper_rendered_no_roi: paper_whole.realtime_factor,
        realtime_factor_large_rendered: large_roi.realtime_factor,
        realtime_factor_large_rendered_no_roi: large_whole.realtime_factor,
        ms_per_view_paper_rendered: paper_roi.ms_per_view,
        ms_per_view_paper_rendered_no_roi: paper_whole.ms_per_view,
        ms_per_view_large_rendered: large_roi.ms_per_view,
        ms_per_view_large_rendered_no_roi: large_whole.ms_per_view,
        realtime_factor_paper_rendered_rolling: paper_rolling.realtime_factor,
        ms_per_view_paper_rendered_rolling: paper_rolling.ms_per_view,
        roi_full_view_fraction_paper: paper_roi.full_view_fraction,
        roi_full_view_fraction_large: large_roi.full_view_fraction,
        roi_full_as_windows_fraction_paper: paper_roi.full_as_windows_fraction,
        roi_full_as_windows_fraction_large: large_roi.full_as_windows_fraction,
        realtime_factor_paper_latency1_pipelined,
        realtime_factor_paper_latency1_unpipelined,
        rendered_seconds: params.rendered_seconds,
        rendered_repeats: params.rendered_repeats.max(1),
        peak_rss_mb: crate::record::memory::memory_use().map(|m| m.peak_rss_mb),
    })
}

/// What one rendered closed loop measured.
struct LoopFigures {
    /// Simulated seconds per wall second.
    realtime_factor: f64,
    /// Wall ms per rendered view, everything included.
    ms_per_view: f64,
    /// Share of the views rendered whole (1 without `roi`).
    full_view_fraction: f64,
    /// Of those, the share rendered as windows around every marker.
    full_as_windows_fraction: f64,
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
             \x20 {:.0} views/s as region-of-interest windows with their readback ({:.3} ms per view), \
             {:.0} without ({:.3} ms)\n\
             \x20 read by a {} µs rolling shutter: {:.0} views/s whole with readback ({:.3} ms), {:.0} without \
             ({:.3} ms); as windows {:.0} views/s ({:.3} ms), {:.0} without ({:.3} ms)\n\
             feature extraction: CPU {:.3} ms per view (one thread), {:.3} ms over the windows; \
             GPU {:.3} ms per view (moments only)\n\
             analytic closed loop (paper): {:.3e} follower control steps/s\n\
             rendered closed loop, 100 Hz, {} s simulated, no outputs, medians of {} runs:\n\
             \x20 paper (8 views/frame):  roi {:.3}× real time ({:.3} ms per view for everything, \
             {:.1} % of views whole, {:.0} % of those as windows around every marker), \
             without roi {:.3}× ({:.3} ms), read by the rolling shutter (roi) {:.3}× ({:.3} ms)\n\
             \x20 large (32 views/frame): roi {:.3}× real time ({:.3} ms per view for everything, \
             {:.1} % of views whole, {:.0} % of those as windows around every marker), \
             without roi {:.3}× ({:.3} ms)\n\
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
            self.views_per_s_roi,
            1e3 / self.views_per_s_roi,
            self.views_per_s_roi_no_readback,
            1e3 / self.views_per_s_roi_no_readback,
            ROLLING_LINE_TIME_S * 1e6,
            self.views_per_s_rolling,
            1e3 / self.views_per_s_rolling,
            self.views_per_s_rolling_no_readback,
            1e3 / self.views_per_s_rolling_no_readback,
            self.views_per_s_roi_rolling,
            1e3 / self.views_per_s_roi_rolling,
            self.views_per_s_roi_rolling_no_readback,
            1e3 / self.views_per_s_roi_rolling_no_readback,
            self.extract_cpu_ms_per_view,
            self.extract_cpu_ms_per_view_roi,
            self.extract_gpu_ms_per_view,
            self.analytic_follower_steps_per_s,
            self.rendered_seconds,
            self.rendered_repeats,
            self.realtime_factor_paper_rendered,
            self.ms_per_view_paper_rendered,
            100.0 * self.roi_full_view_fraction_paper,
            100.0 * self.roi_full_as_windows_fraction_paper,
            self.realtime_factor_paper_rendered_no_roi,
            self.ms_per_view_paper_rendered_no_roi,
            self.realtime_factor_paper_rendered_rolling,
            self.ms_per_view_paper_rendered_rolling,
            self.realtime_factor_large_rendered,
            self.ms_per_view_large_rendered,
            100.0 * self.roi_full_view_fraction_large,
            100.0 * self.roi_full_as_windows_fraction_large,
            self.realtime_factor_large_rendered_no_roi,
            self.ms_per_view_large_rendered_no_roi,
            self.realtime_factor_paper_latency1_pipelined,
            self.realtime_factor_paper_latency1_unpipelined,
            self.peak_rss_mb.map_or("unknown".into(), |m| format!("{m:.1} MB")),
        )
    }
}
