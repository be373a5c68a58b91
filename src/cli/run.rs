//! `stereoservo run` (the default command): a scenario closed-loop, with
//! every output finished whether the run completes, fails or is
//! interrupted.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Result;
use clap::Args;

use stereoservo::Error;
use stereoservo::record::csv::TimeseriesCsv;
use stereoservo::record::frames::FrameWriter;
use stereoservo::record::mcap::McapRecorder;
use stereoservo::record::summary::{sight_statement, summary_json};
use stereoservo::record::{prepare_output_dir, write_atomic};
use stereoservo::render::{self, GpuContext};
use stereoservo::rendered::Rendered;
use stereoservo::scenario::{Override, Scenario};
use stereoservo::sim::{self, Analytic, Measurement};

use super::outputs::Outputs;
use super::{Measure, ScenarioArgs, bad_input};

#[derive(Debug, Args)]
pub(super) struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// How followers measure their neighbours.
    #[arg(long, value_enum, default_value_t = Measure::Rendered)]
    measure: Measure,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Override the scenario's duration, s: `--set duration=T`.
    #[arg(long)]
    duration: Option<f64>,
    /// Override the scenario's seed: `--set seed=N`.
    #[arg(long)]
    seed: Option<u64>,
    /// Std of Gaussian jitter on every measured centroid, px: `--set noise.centroid_sigma_px=P`.
    #[arg(long, value_name = "P")]
    noise_px: Option<f64>,
    /// Std of Gaussian noise added to the rendered images, grey levels: `--set noise.pixel_sigma=G`.
    #[arg(long, value_name = "G")]
    pixel_sigma: Option<f64>,
    /// Turn the RBF term off (ablation): `--set controller.rbf=false`.
    #[arg(long)]
    no_rbf: bool,
    /// Write image sequences to DIR/frames/ (rendered measurement).
    #[arg(long)]
    frames: bool,
    /// Do not write run.mcap.
    #[arg(long)]
    no_mcap: bool,
    /// Make ffmpeg (if on PATH) turn the overview frames into overview.mp4 (implies --frames).
    #[arg(long)]
    video: bool,
    /// Test hook: a NaN torque at this simulated time.
    #[arg(long, hide = true, value_name = "T")]
    inject_nan_at: Option<f64>,
    /// Test hook: destroy the GPU device at this simulated time.
    #[arg(long, hide = true, value_name = "T")]
    inject_gpu_loss_at: Option<f64>,
    /// Replace the outputs of an earlier run in --out (otherwise refused).
    #[arg(long)]
    force: bool,
    /// Keep one camera frame in N for the images of run.mcap and --frames.
    #[arg(long, default_value_t = 10, value_name = "N")]
    image_every: usize,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            scenario: ScenarioArgs::default(),
            measure: Measure::Rendered,
            out: PathBuf::from("out"),
            duration: None,
            seed: None,
            noise_px: None,
            pixel_sigma: None,
            no_rbf: false,
            frames: false,
            no_mcap: false,
            video: false,
            inject_nan_at: None,
            inject_gpu_loss_at: None,
            force: false,
            image_every: 10,
            quiet: false,
        }
    }
}

/// Set by the Ctrl-C handler; the run loop stops at the next camera frame
/// and every output is finished.
static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

pub(super) fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst));
}

pub(super) fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Stage two of the configuration: the scenario with the command line's
/// shorthands and `--set`s applied and validated, and the checks that
/// depend on the measurement.
fn configured_scenario(args: &RunArgs) -> Result<Scenario> {
    let mut shorthands = Vec::new();
    if let Some(d) = args.duration {
        shorthands.push(Override::flag("--duration", "duration", d));
    }
    if let Some(seed) = args.seed {
        let seed = i64::try_from(seed).map_err(|_| {
            bad_input(format!(
                "--seed {seed}: at most {} (TOML integers are 64-bit signed)",
                i64::MAX
            ))
        })?;
        shorthands.push(Override::flag("--seed", "seed", seed));
    }
    if let Some(p) = args.noise_px {
        shorthands.push(Override::flag("--noise-px", "noise.centroid_sigma_px", p));
    }
    if let Some(g) = args.pixel_sigma {
        shorthands.push(Override::flag("--pixel-sigma", "noise.pixel_sigma", g));
    }
    if args.no_rbf {
        shorthands.push(Override::flag("--no-rbf", "controller.rbf", false));
    }
    let scenario = args.scenario.load(shorthands)?;
    if args.image_every == 0 {
        return Err(bad_input("--image-every must be at least 1".into()));
    }
    if (args.frames || args.video) && args.measure == Measure::Analytic {
        return Err(bad_input(
            "--frames writes the rendered camera images: use --measure rendered".into(),
        ));
    }
    if args.measure == Measure::Analytic && scenario.noise().touches_pixels() {
        return Err(bad_input(
            "[noise] pixel_sigma, full_well and exposure_s act on rendered images, which --measure analytic \
             has none of; set them to 0, or use centroid_sigma_px / --noise-px"
                .into(),
        ));
    }
    Ok(scenario)
}

/// What `run` writes into its output directory.
fn run_owns(name: &str) -> bool {
    matches!(
        name,
        "summary.json" | "timeseries.csv" | "run.mcap" | "plots" | "frames" | "overview.mp4"
    )
}

pub(super) fn run(args: RunArgs) -> Result<()> {
    let scenario = configured_scenario(&args)?;
    let wants_frames = args.frames || args.video;
    // The GPU before any file: a machine without an adapter fails with
    // nothing written and nothing of an earlier run removed. One context
    // serves the measurement and the frame writer.
    let (mut measurement, ctx): (Box<dyn Measurement>, Option<Arc<GpuContext>>) = match args.measure {
        Measure::Analytic => (Box::new(Analytic::new(scenario.seed())), None),
        Measure::Rendered => {
            render::check_distinct_colours(&scenario)?;
            let ctx = Arc::new(GpuContext::new()?);
            let mut rendered = Rendered::new(ctx.clone(), &scenario)?;
            rendered.inject_gpu_loss_at(args.inject_gpu_loss_at);
            if wants_frames || !args.no_mcap {
                rendered.keep_images_every(args.image_every);
            }
            (Box::new(rendered), Some(ctx))
        }
    };
    prepare_output_dir(&args.out, &run_owns, args.force)?;
    let summary_path = args.out.join("summary.json");
    let csv = TimeseriesCsv::create(&args.out.join("timeseries.csv"), &scenario)?;
    if let Some(a) = measurement.adapter() {
        log::info!("adapter: {} ({})", a.name, a.backend);
    }
    if !args.quiet {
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
    let frames = match (&ctx, wants_frames) {
        (Some(ctx), true) => Some(FrameWriter::new(
            ctx.clone(),
            &args.out.join("frames"),
            &scenario,
            args.image_every,
        )?),
        _ => None,
    };
    let mcap = if args.no_mcap {
        None
    } else {
        Some(McapRecorder::create(
            &args.out.join("run.mcap"),
            &scenario,
            args.image_every,
        )?)
    };
    let mut outputs = Outputs::new(&scenario, csv, frames, mcap, !args.quiet, interrupted);
    let ended = sim::Simulation::new(&scenario)
        .with_nan_torque_at(args.inject_nan_at)
        .run_to_end(measurement.as_mut(), &mut outputs);
    let report = ended.report;
    // Everything up to a failure is still worth having: every output is
    // finished, the summary says how the run ended. The first failure is
    // the one reported; later ones (a full disk while finishing) only warn.
    let mut failure = ended.failure;
    let memory = outputs.finish(&mut failure, report.ended_at_s);
    if args.video && failure.is_none() {
        make_video(&args.out, &scenario, args.image_every, args.quiet);
    }
    let mut summary = summary_json(&scenario, &report, failure.as_ref());
    summary["memory"] = serde_json::json!(
        memory
            .iter()
            .map(|(t, m)| serde_json::json!({ "t_s": t, "rss_mb": m.rss_mb, "peak_rss_mb": m.peak_rss_mb }))
            .collect::<Vec<_>>()
    );
    keep(
        &mut failure,
        write_atomic(&summary_path, |w| {
            serde_json::to_writer_pretty(&mut *w, &summary)?;
            writeln!(w)
        }),
    );
    keep(
        &mut failure,
        stereoservo::record::figures::write_figures(&args.out).map(|_| ()),
    );
    if !args.quiet {
        print_report(&report, &args.out);
    }
    // What was lost ends the run, on stderr, whether or not it succeeded.
    for line in sight_statement(&report) {
        eprintln!("sight: {line}");
    }
    match failure {
        None => Ok(()),
        Some(e) => {
            eprintln!(
                "the run stopped at t = {:.3} s; {} holds everything up to then (summary.json: \"status\": \"{}\")",
                report.ended_at_s,
                args.out.display(),
                summary["status"].as_str().unwrap_or("failed")
            );
            Err(e.into())
        }
    }
}

/// Keeps the first failure of a run; later ones only warn.
pub(super) fn keep(failure: &mut Option<Error>, result: stereoservo::Result<()>) {
    if let Err(e) = result {
        match failure {
            None => *failure = Some(e),
            Some(_) => eprintln!("warning: {e}"),
        }
    }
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

fn print_report(report: &sim::RunReport, out: &Path) {
    println!(
        "{:<6} {:>14} {:>12} {:>12} {:>10} {:>6} {:>9} {:>11} {:>9}",
        "robot", "containment mm", "hull entry s", "final |e| px", "σ px", "lost", "settle s", "min dist mm", "peak τ"
    );
    let time = |t: Option<f64>| t.map_or("never".into(), |t| format!("{t:.3}"));
    for f in &report.followers {
        println!(
            "{:<6} {:>14.4} {:>12} {:>12.4} {:>10.3} {:>6} {:>9} {:>11} {:>9.2}",
            f.id,
            f.final_containment_error_m * 1e3,
            time(f.hull_entry_time_s),
            f.final_image_error_px,
            f.final_sigma_px,
            f.lost_measurements,
            time(f.image_settling_time_s),
            f.min_distance
                .as_ref()
                .map_or("-".into(), |m| format!("{:.1} {}", m.distance_m * 1e3, m.robot)),
            f.peak_torque_nm,
        );
    }
    if report.path_crossings > 0 {
        println!(
            "{} pairs of followers crossed paths (summary.json: path_crossings)",
            report.path_crossings
        );
    }
    let t = &report.timing;
    println!(
        "{} control steps, {} camera frames in {:.3} s wall ({:.1}× real time); outputs in {}",
        t.control_steps,
        t.camera_frames,
        t.wall_s,
        t.realtime_factor,
        out.display()
    );
}
