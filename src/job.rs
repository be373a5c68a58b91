//! One run, as the command line (`stereoservo run`) and the Python package
//! start it: the measurement set up, the output directory prepared (or no
//! files at all), the loop run to its end, every output finished whether
//! it completes, fails or is interrupted, and what it gives back (the
//! report, summary.json's content, the time series).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::control::Controller;
use crate::error::{Error, Result};
use crate::estimate::Estimator;
use crate::record::csv::{Timeseries, TimeseriesCsv};
use crate::record::frames::FrameWriter;
use crate::record::live::LiveServer;
use crate::record::lock::RunLock;
use crate::record::mcap::McapRecorder;
use crate::record::outputs::{Outputs, keep};
use crate::record::summary::summary_json;
use crate::record::{prepare_output_dir, write_atomic};
use crate::render::{self, GpuContext};
use crate::rendered::Rendered;
use crate::scenario::Scenario;
use crate::sim::{self, Analytic, Faults, Measurement, RunReport};

/// How followers measure their neighbours (`--measure`, Python's
/// `measure=`): its names are spelt here only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MeasureKind {
    /// Rendered stereo frames and feature extraction (the default).
    Rendered,
    /// Exact pinhole projection of the marker centres.
    Analytic,
}

impl MeasureKind {
    /// Its name, as `--measure` and Python take it.
    pub fn name(self) -> String {
        use clap::ValueEnum;
        match self.to_possible_value() {
            Some(v) => v.get_name().to_owned(),
            None => unreachable!("every kind has a name"),
        }
    }
}

impl std::str::FromStr for MeasureKind {
    type Err = String;

    /// The kind of a name; a wrong one names the right ones.
    fn from_str(name: &str) -> std::result::Result<Self, String> {
        use clap::ValueEnum;
        <Self as ValueEnum>::from_str(name, false).map_err(|_| {
            let names: Vec<String> = Self::value_variants()
                .iter()
                .map(|k| format!("\"{}\"", k.name()))
                .collect();
            format!("measure must be {}, got {name:?}", names.join(" or "))
        })
    }
}

/// What to run and what to write.
#[derive(Debug, Clone)]
pub struct RunJob {
    pub scenario: Scenario,
    pub measure: MeasureKind,
    /// Output directory; `None`: no files at all (the results come back
    /// in [`RunOutcome`] only).
    pub out: Option<PathBuf>,
    /// Write run.mcap (with `out`). Default true.
    pub mcap: bool,
    /// Write image sequences to `out/frames/` (rendered). Default false.
    pub frames: bool,
    /// Make ffmpeg (if on PATH) turn the overview frames into overview.mp4.
    pub video: bool,
    /// Keep one camera frame in this many for the images of run.mcap and
    /// `frames/`. Default 10.
    pub image_every: usize,
    /// Replace the outputs of an earlier run in `out`.
    pub force: bool,
    /// Say on stderr what runs and show a progress bar on a terminal.
    pub announce: bool,
    /// Serve run.mcap's channels over the Foxglove WebSocket protocol on
    /// this port while the run goes (`--live`, `--live-port`).
    pub live: Option<u16>,
    /// Pace the loop to the wall clock (simulated time no faster than
    /// real time).
    pub realtime: bool,
    /// The faults a test injects (none in a user's run).
    #[doc(hidden)]
    pub faults: Faults,
}

impl RunJob {
    /// `scenario` measured by `measure`, writing nothing, with the
    /// command line's defaults otherwise.
    pub fn new(scenario: Scenario, measure: MeasureKind) -> Self {
        Self {
            scenario,
            measure,
            out: None,
            mcap: true,
            frames: false,
            video: false,
            image_every: 10,
            force: false,
            announce: false,
            live: None,
            realtime: false,
            faults: Faults::default(),
        }
    }

    /// The checks that depend on the measurement and the outputs.
    pub fn check(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::Unsupported(m.into()));
        if self.image_every == 0 {
            return bad("--image-every must be at least 1");
        }
        if (self.frames || self.video) && self.measure == MeasureKind::Analytic {
            return bad("--frames writes the rendered camera images: use --measure rendered");
        }
        if self.live.is_some() && self.out.is_some() && !self.mcap {
            return bad("--live serves run.mcap's channels: drop --no-mcap");
        }
        if self.measure == MeasureKind::Analytic && self.scenario.noise().touches_pixels() {
            return bad(
                "[noise] pixel_sigma, full_well and exposure_s act on rendered images, which --measure analytic \
                 has none of; set them to 0, or use centroid_sigma_px / --noise-px",
            );
        }
        Ok(())
    }
}

/// What a run gives back. `failure` is how it stopped early, if it did:
/// the outputs then hold everything up to it.
#[derive(Debug)]
pub struct RunOutcome {
    pub report: RunReport,
    /// summary.json's content.
    pub summary: serde_json::Value,
    pub timeseries: Timeseries,
    pub failure: Option<Error>,
}

/// What `run` writes into its output directory.
fn run_owns(name: &str) -> bool {
    matches!(
        name,
        "summary.json" | "timeseries.csv" | "run.mcap" | "plots" | "frames" | "overview.mp4"
    )
}

/// Runs `job`; `interrupted` is asked at every camera frame (Ctrl-C). An
/// error before the loop (bad input, no GPU, an output directory an
/// earlier run owns) writes nothing; one in the loop comes back in
/// [`RunOutcome::failure`] with every output finished.
pub fn run_job(job: &RunJob, interrupted: fn() -> bool) -> Result<RunOutcome> {
    run_job_with(job, Plugins::default(), interrupted)
}

/// Makes a follower's estimator of one neighbour (given its robot index).
pub type EstimatorFactory = Box<dyn FnMut(usize) -> Box<dyn Estimator> + Send>;

/// Laws and estimators of the caller's own for some followers (by index,
/// in the scenario's order), in place of the scenario's (Python's).
#[derive(Default)]
pub struct Plugins {
    pub laws: Vec<(usize, Box<dyn Controller>)>,
    pub estimators: Vec<(usize, EstimatorFactory)>,
}

/// [`run_job`] with the followers' [`Plugins`].
pub fn run_job_with(job: &RunJob, plugins: Plugins, interrupted: fn() -> bool) -> Result<RunOutcome> {
    job.check()?;
    let mut simulation = sim::Simulation::new(&job.scenario).with_faults(job.faults);
    for (index, law) in plugins.laws {
        simulation = simulation.with_controller(index, law)?;
    }
    for (index, mut make) in plugins.estimators {
        simulation = simulation.with_estimators(index, &mut make)?;
    }
    let scenario = &job.scenario;
    let wants_frames = job.out.is_some() && (job.frames || job.video);
    let wants_mcap = job.out.is_some() && job.mcap;
    // The channels are logged for the file, a live view, or both.
    let records = wants_mcap || job.live.is_some();
    // The GPU before any file: a machine without an adapter fails with
    // nothing written and nothing of an earlier run removed. One context
    // serves the measurement and the frame writer.
    let (mut measurement, ctx): (Box<dyn Measurement>, Option<Arc<GpuContext>>) = match job.measure {
        MeasureKind::Analytic => (Box::new(Analytic::new(scenario.seed())), None),
        MeasureKind::Rendered => {
            render::check_distinct_colours(scenario)?;
            let ctx = Arc::new(GpuContext::new()?);
            let mut rendered = Rendered::new(ctx.clone(), scenario)?;
            rendered.with_faults(&job.faults);
            if wants_frames || records {
                rendered.keep_images_every(job.image_every);
            }
            (Box::new(rendered), Some(ctx))
        }
    };
    // The port before any file, as the GPU: one in use writes nothing.
    let live = job.live.map(LiveServer::start).transpose()?;
    if let (Some(server), true) = (&live, job.announce) {
        eprintln!(
            "live view: Foxglove → Open connection → ws://localhost:{}",
            server.port()
        );
    }
    // Held to the end of the run: a kill leaves it, which tells the next
    // run into `out` what happened.
    let lock = job
        .out
        .as_ref()
        .map(|out| RunLock::acquire(out, &run_owns, job.force))
        .transpose()?;
    let csv = match &job.out {
        Some(out) => {
            prepare_output_dir(out, &run_owns, job.force)?;
            Some(TimeseriesCsv::create(&out.join("timeseries.csv"), scenario)?)
        }
        None => None,
    };
    if let Some(a) = measurement.adapter() {
        log::info!("adapter: {} ({})", a.name, a.backend);
    }
    if job.announce {
        if let Some(a) = measurement.adapter() {
            eprintln!("adapter: {} ({})", a.name, a.backend);
        }
        eprintln!(
            "running `{}`: {} followers, {} leaders, {} s at dt = {} s, camera {} Hz, measure {}",
            scenario.name(),
            scenario.followers().len(),
            scenario.leaders().len(),
            scenario.duration(),
            scenario.dt(),
            scenario.camera_rate_hz(),
            measurement.name()
        );
    }
    let frames = match (&ctx, &job.out, wants_frames) {
        (Some(ctx), Some(out), true) => Some(FrameWriter::new(
            ctx.clone(),
            &out.join("frames"),
            scenario,
            job.image_every,
        )?),
        _ => None,
    };
    let file = job.out.as_ref().filter(|_| wants_mcap).map(|out| out.join("run.mcap"));
    let mcap = match (&live, records) {
        (Some(server), _) => Some(McapRecorder::with_context(
            file.as_deref(),
            scenario,
            job.image_every,
            server.context(),
        )?),
        (None, true) => Some(McapRecorder::create(
            file.as_deref().expect("a file where there is no live view"),
            scenario,
            job.image_every,
        )?),
        (None, false) => None,
    };
    let mut outputs = Outputs::new(scenario, csv, frames, mcap, job.announce, interrupted).paced(job.realtime);
    let ended = simulation.run_to_end(measurement.as_mut(), &mut outputs);
    let report = ended.report;
    // Everything up to a failure is still worth having: every output is
    // finished, the summary says how the run ended. The first failure is
    // the one reported; later ones (a full disk while finishing) only warn.
    let mut failure = ended.failure;
    let (timeseries, memory) = outputs.finish(&mut failure, report.ended_at_s);
    if let Some(server) = live {
        server.stop();
    }
    if let Some(out) = &job.out
        && job.video
        && failure.is_none()
    {
        make_video(out, scenario, job.image_every, !job.announce);
    }
    let mut summary = summary_json(scenario, &report, failure.as_ref());
    summary["memory"] = serde_json::json!(
        memory
            .iter()
            .map(|(t, m)| serde_json::json!({ "t_s": t, "rss_mb": m.rss_mb, "peak_rss_mb": m.peak_rss_mb }))
            .collect::<Vec<_>>()
    );
    if let Some(out) = &job.out {
        keep(
            &mut failure,
            write_atomic(&out.join("summary.json"), |w| {
                serde_json::to_writer_pretty(&mut *w, &summary)?;
                writeln!(w)
            }),
        );
        keep(&mut failure, crate::record::figures::write_figures(out).map(|_| ()));
    }
    // Every output finished: the directory is free again.
    drop(lock);
    Ok(RunOutcome {
        report,
        summary,
        timeseries,
        failure,
    })
}

/// overview.mp4 from the overview frames, if ffmpeg is on PATH.
fn make_video(out: &Path, scenario: &Scenario, every: usize, quiet: bool) {
    let fps = (scenario.camera_rate_hz() / every as f64).max(1.0);
    let pattern = out.join("frames").join("overview_%06d.png");
    let status = std::process::Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-framerate", &format!("{fps}"), "-i"])
        .arg(&pattern)
        .args(["-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
        .arg(out.join("overview.mp4"))
        .status();
    match status {
        Ok(s) if s.success() => {
            if !quiet {
                eprintln!("video: {}", out.join("overview.mp4").display());
            }
        }
        Ok(s) => eprintln!(
            "warning: ffmpeg failed ({s}); the frames are in {}",
            out.join("frames").display()
        ),
        Err(_) => eprintln!(
            "note: --video skipped, ffmpeg is not on PATH; the frames are in {}",
            out.join("frames").display()
        ),
    }
}
