//! `stereoservo run` (the default command): a scenario closed-loop, with
//! every output finished whether the run completes, fails or is
//! interrupted.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;

use stereoservo::job::{MeasureKind, RunJob, run_job};
use stereoservo::record::summary::sight_statement;
use stereoservo::scenario::{Override, Scenario};
use stereoservo::sim;

use super::{ScenarioArgs, bad_input};

#[derive(Debug, Args)]
pub(super) struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// How followers measure their neighbours.
    #[arg(long, value_enum, default_value_t = MeasureKind::Rendered)]
    measure: MeasureKind,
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
    /// Test hook: the region-of-interest speed bound takes robot N's marker
    /// (index in the scenario's order) to stand still.
    #[arg(long, hide = true, value_name = "N")]
    inject_roi_still: Option<usize>,
    /// Replace the outputs of an earlier run in --out (otherwise refused).
    #[arg(long)]
    force: bool,
    /// Keep one camera frame in N for the images of run.mcap and --frames.
    #[arg(long, default_value_t = 10, value_name = "N")]
    image_every: usize,
    /// Serve every channel of run.mcap over the Foxglove WebSocket protocol
    /// while the run goes (Foxglove → Open connection → ws://localhost:PORT).
    #[arg(long)]
    live: bool,
    /// The live view's port.
    #[arg(long, default_value_t = 8765, value_name = "PORT", requires = "live")]
    live_port: u16,
    /// Pace the loop to the wall clock (simulated time no faster than real time).
    #[arg(long)]
    realtime: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            scenario: ScenarioArgs::default(),
            measure: MeasureKind::Rendered,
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
            inject_roi_still: None,
            force: false,
            image_every: 10,
            live: false,
            live_port: 8765,
            realtime: false,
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
    args.scenario.load(shorthands)
}

pub(super) fn run(args: RunArgs) -> Result<()> {
    let job = RunJob {
        scenario: configured_scenario(&args)?,
        measure: args.measure,
        out: Some(args.out.clone()),
        mcap: !args.no_mcap,
        frames: args.frames,
        video: args.video,
        image_every: args.image_every,
        force: args.force,
        announce: !args.quiet,
        live: args.live.then_some(args.live_port),
        realtime: args.realtime,
        faults: sim::Faults {
            nan_torque_at: args.inject_nan_at,
            gpu_loss_at: args.inject_gpu_loss_at,
            roi_still: args.inject_roi_still,
        },
    };
    let outcome = run_job(&job, interrupted)?;
    let report = &outcome.report;
    if !args.quiet {
        print_report(report, &args.out);
    }
    // What was lost ends the run, on stderr, whether or not it succeeded.
    for line in sight_statement(report) {
        eprintln!("sight: {line}");
    }
    match outcome.failure {
        None => Ok(()),
        Some(e) => {
            eprintln!(
                "the run stopped at t = {:.3} s; {} holds everything up to then (summary.json: \"status\": \"{}\")",
                report.ended_at_s,
                args.out.display(),
                outcome.summary["status"].as_str().unwrap_or("failed")
            );
            Err(e.into())
        }
    }
}

fn print_report(report: &sim::RunReport, out: &Path) {
    let [t0, t1] = report.metrics_window_s;
    println!(
        "{:<6} {:>12} {:>16} {:>12} {:>12} {:>10} {:>6} {:>9} {:>11} {:>9}",
        "robot",
        "final mm",
        if t1 > t0 {
            format!("RMS {t0:.0}-{t1:.0} s mm")
        } else {
            "steady RMS mm".into()
        },
        "hull entry s",
        "final |e| px",
        "σ px",
        "lost",
        "settle s",
        "min dist mm",
        "peak τ"
    );
    let time = |t: Option<f64>| t.map_or("never".into(), |t| format!("{t:.3}"));
    for f in &report.followers {
        println!(
            "{:<6} {:>12.4} {:>16} {:>12} {:>12.4} {:>10.3} {:>6} {:>9} {:>11} {:>9.2}",
            f.id,
            f.final_containment_error_m * 1e3,
            f.steady
                .containment_rms_m
                .map_or("-".into(), |rms| format!("{:.4}", rms * 1e3)),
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
    if report.followers.iter().any(|f| f.steady.containment_rms_m.is_none()) {
        println!(
            "no steady-state figures: the run ends at {:.3} s, where the metrics window [{t0}, ·] s starts ([metrics] \
             window; `--duration` longer, or `--set metrics.window=[T0]`)",
            report.ended_at_s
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
