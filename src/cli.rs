//! Command line (DESIGN.md §5). Two stages, as ripgrep: clap parses raw
//! arguments, then they are checked against the scenario before any work
//! starts. Everything here returns `anyhow`; the exit code comes from the
//! library error inside it.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};

use stereoservo::Error;
use stereoservo::model::kinematics;
use stereoservo::record::csv::TimeseriesCsv;
use stereoservo::record::frames::FrameWriter;
use stereoservo::record::mcap::McapRecorder;
use stereoservo::record::png::write_png;
use stereoservo::record::summary::summary_json;
use stereoservo::record::{prepare_output_dir, write_atomic};
use stereoservo::render::{self, GpuContext};
use stereoservo::scenario::Scenario;
use stereoservo::sim::{self, Analytic, Measurement, Rendered};
use stereoservo::vision::camera::project_stereo;

#[derive(Debug, Parser)]
#[command(
    name = "stereoservo",
    version,
    about = "Stereo visual-servo simulator for multi-robot containment control"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario closed-loop and write summary.json and timeseries.csv.
    Run(RunArgs),
    /// Validate a scenario and print the graph analysis and containment weights.
    Check(CheckArgs),
    /// Render one stereo frame per follower and the overview at a time of an analytic run.
    Render(RenderArgs),
    /// Run the scenario over noise levels × seeds; sweep.csv and sweep.png.
    Sweep(SweepArgs),
    /// Throughput on this machine: rendering, extraction, analytic and rendered closed loops.
    Bench(BenchArgs),
    /// Redraw a finished run's figures (DIR/plots/) from its timeseries.csv.
    Plot {
        /// The run's output directory.
        dir: PathBuf,
    },
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
#[command(group(clap::ArgGroup::new("noise").required(true).args(["noise_px", "pixel_sigma"])))]
struct SweepArgs {
    #[command(subcommand)]
    action: Option<SweepAction>,
    /// Scenario file, or the name of a built-in scenario.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// Centroid jitter levels, px, comma-separated (e.g. 0,0.5,1,2).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    noise_px: Option<Vec<f64>>,
    /// Image noise levels, grey levels, comma-separated (e.g. 0,4,8).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pixel_sigma: Option<Vec<f64>>,
    /// Seeds per level: the scenario's seed, seed + 1, …
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// How followers measure their neighbours.
    #[arg(long, value_enum, default_value_t = Measure::Rendered)]
    measure: Measure,
    /// Override the scenario's duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Run only slice i of n of the grid (1 ≤ i ≤ n), e.g. a job array's task.
    #[arg(long, value_name = "i/n")]
    shard: Option<String>,
    /// Runs in parallel (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Replace the CSV and plot of an earlier sweep (or the same shard) in --out.
    #[arg(long)]
    force: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Subcommand)]
enum SweepAction {
    /// Join shards' CSVs into one sweep.csv and sweep.png.
    Merge {
        /// The shards' CSV files.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Replace an earlier sweep.csv and sweep.png in --out.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Measure {
    /// Rendered stereo frames and feature extraction (the default).
    Rendered,
    /// Exact pinhole projection of the marker centres.
    Analytic,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Scenario file, or the name of a built-in scenario.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// How followers measure their neighbours.
    #[arg(long, value_enum, default_value_t = Measure::Rendered)]
    measure: Measure,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Override the scenario's duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Std of Gaussian jitter on every measured centroid, px ([noise] centroid_sigma_px).
    #[arg(long, value_name = "P")]
    noise_px: Option<f64>,
    /// Std of Gaussian noise added to the rendered images, grey levels ([noise] pixel_sigma).
    #[arg(long, value_name = "G")]
    pixel_sigma: Option<f64>,
    /// Turn the RBF term off (ablation).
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
            scenario: "paper".into(),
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

#[derive(Debug, Args)]
struct RenderArgs {
    /// Scenario file, or the name of a built-in scenario.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// Simulated time of the frame, s (the state of an analytic run then).
    #[arg(long, default_value_t = 0.0)]
    t: f64,
    /// Output directory.
    #[arg(long, default_value = "out/render")]
    out: PathBuf,
    /// Samples per pixel (1, 4 or 8); overrides [render] msaa.
    #[arg(long)]
    msaa: Option<u32>,
    /// Replace the images and features.json of an earlier render in --out.
    #[arg(long)]
    force: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Args)]
struct BenchArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Simulated seconds of each rendered closed loop.
    #[arg(long, default_value_t = 2.0, value_name = "T")]
    rendered_seconds: f64,
    /// Simulated seconds of the analytic closed loop.
    #[arg(long, default_value_t = 20.0, value_name = "T")]
    analytic_seconds: f64,
    /// Frames (of 8 views) rendered for each rendering figure.
    #[arg(long, default_value_t = 60, value_name = "N")]
    render_frames: usize,
}

#[derive(Debug, Args)]
struct CheckArgs {
    /// Scenario file, or the name of a built-in scenario.
    #[arg(long, default_value = "paper")]
    scenario: String,
}

/// Set by the Ctrl-C handler; the run loop stops at the next camera frame
/// and every output is finished.
static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst));
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(args) => run(args),
        Command::Check(args) => check(args),
        Command::Render(args) => render(args),
        Command::Sweep(args) => sweep(args),
        Command::Bench(args) => bench(args),
        Command::Plot { dir } => stereoservo::record::figures::write_figures(&dir)
            .map(|files| {
                for f in files {
                    println!("{}", f.display());
                }
            })
            .map_err(Into::into),
    };
    match result {
        Ok(()) => 0,
        Err(err) => {
            eprintln!("error: {err:#}");
            err.downcast_ref::<Error>().map_or(1, Error::exit_code)
        }
    }
}

fn bad_input(message: String) -> anyhow::Error {
    Error::Unsupported(message).into()
}

/// Stage two of the configuration: the scenario with the command line's
/// overrides, checked.
fn configured_scenario(args: &RunArgs) -> Result<Scenario> {
    let mut scenario = Scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        scenario.set_duration(d)?;
    }
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    if let Some(p) = args.noise_px {
        if !(p.is_finite() && p >= 0.0) {
            return Err(bad_input(format!("--noise-px must be a finite number ≥ 0, got {p}")));
        }
        scenario.noise.centroid_sigma_px = p;
    }
    if let Some(g) = args.pixel_sigma {
        if !(g.is_finite() && g >= 0.0) {
            return Err(bad_input(format!("--pixel-sigma must be a finite number ≥ 0, got {g}")));
        }
        scenario.noise.pixel_sigma = g;
    }
    if args.no_rbf {
        scenario.controller.use_rbf = false;
    }
    scenario.inject_nan_at = args.inject_nan_at;
    scenario.inject_gpu_loss_at = args.inject_gpu_loss_at;
    if args.image_every == 0 {
        return Err(bad_input("--image-every must be at least 1".into()));
    }
    if (args.frames || args.video) && args.measure == Measure::Analytic {
        return Err(bad_input(
            "--frames writes the rendered camera images: use --measure rendered".into(),
        ));
    }
    if args.measure == Measure::Analytic && scenario.noise.touches_pixels() {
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

fn run(args: RunArgs) -> Result<()> {
    let scenario = configured_scenario(&args)?;
    // The GPU before any file: a machine without an adapter fails with
    // nothing written and nothing of an earlier run removed.
    let mut measurement: Box<dyn Measurement> = match args.measure {
        Measure::Analytic => Box::new(Analytic::new(scenario.seed)),
        Measure::Rendered => {
            let mut rendered = Rendered::new(&scenario)?;
            if args.frames || args.video || !args.no_mcap {
                rendered.keep_images_every(args.image_every);
            }
            Box::new(rendered)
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
            scenario.name,
            scenario.followers.len(),
            scenario.leaders.len(),
            scenario.duration,
            scenario.dt,
            scenario.camera_rate_hz,
            measurement.name()
        );
    }
    let frames = if args.frames || args.video {
        Some(FrameWriter::new(&args.out.join("frames"), &scenario, args.image_every)?)
    } else {
        None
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
    let progress = (!args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let bar = indicatif::ProgressBar::new((scenario.duration * 1000.0) as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} t = {pos} / {len} ms simulated  {msg}  ETA {eta}")
                .expect("a valid template"),
        );
        bar
    });
    let mut outputs = Outputs {
        scenario: &scenario,
        csv,
        frames,
        mcap,
        progress,
        started: std::time::Instant::now(),
        memory: Vec::new(),
        next_memory_t: 0.0,
    };
    let ended = sim::Simulation::new(&scenario).run_to_end(measurement.as_mut(), &mut outputs);
    let report = ended.report;
    // Everything up to a failure is still worth having: every output is
    // finished, the summary says how the run ended. The first failure is
    // the one reported; later ones (a full disk while finishing) only warn.
    let mut failure = ended.failure;
    let Outputs {
        csv,
        frames,
        mcap,
        progress,
        mut memory,
        ..
    } = outputs;
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    keep(&mut failure, csv.finish());
    if let Some(mut f) = frames {
        keep(&mut failure, f.finish());
    }
    if let Some(m) = mcap {
        keep(&mut failure, m.finish());
    }
    if let Some(m) = stereoservo::record::memory::memory_use() {
        memory.push((report.ended_at_s, m));
    }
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
    for line in stereoservo::record::summary::sight_statement(&report) {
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
fn keep(failure: &mut Option<Error>, result: stereoservo::Result<()>) {
    if let Err(e) = result {
        match failure {
            None => *failure = Some(e),
            Some(_) => eprintln!("warning: {e}"),
        }
    }
}

/// Everything a run writes as it goes.
struct Outputs<'a> {
    scenario: &'a Scenario,
    csv: TimeseriesCsv,
    frames: Option<FrameWriter>,
    mcap: Option<McapRecorder>,
    progress: Option<indicatif::ProgressBar>,
    started: std::time::Instant,
    /// Memory use every simulated minute (a long run must stay flat).
    memory: Vec<(f64, stereoservo::record::memory::MemoryUse)>,
    next_memory_t: f64,
}

impl sim::SampleSink for Outputs<'_> {
    fn sample(&mut self, sample: &sim::Sample) -> stereoservo::Result<()> {
        if sample.t >= self.next_memory_t {
            self.next_memory_t += 60.0;
            if let Some(m) = stereoservo::record::memory::memory_use() {
                self.memory.push((sample.t, m));
            }
        }
        if let Some(m) = &mut self.mcap {
            m.sample(sample);
        }
        if let Some(bar) = &self.progress {
            let wall = self.started.elapsed().as_secs_f64();
            bar.set_position((sample.t * 1000.0) as u64);
            if wall > 0.0 {
                bar.set_message(format!("{:.2}× real time", sample.t / wall));
            }
        }
        self.csv.sample(sample)
    }

    fn interrupted(&self) -> bool {
        INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst)
    }

    fn event(&mut self, event: &sim::Event) -> stereoservo::Result<()> {
        log::info!(
            "t = {:.3} s {}: {:?} {}",
            event.t,
            event.follower,
            event.kind,
            event.detail
        );
        if let Some(m) = &mut self.mcap {
            m.event(event);
        }
        Ok(())
    }

    fn camera_frame(
        &mut self,
        index: usize,
        world: &sim::WorldSnapshot,
        set: &sim::MeasurementSet,
        images: &[stereoservo::render::Image],
    ) -> stereoservo::Result<()> {
        if let Some(m) = &mut self.mcap {
            m.camera_frame(index, self.scenario, world, set, images);
        }
        match &mut self.frames {
            Some(f) => f.frame(index, self.scenario, world, images),
            None => Ok(()),
        }
    }
}

/// overview.mp4 from the overview frames, if ffmpeg is on PATH.
fn make_video(out: &Path, scenario: &Scenario, every: usize, quiet: bool) {
    let fps = (scenario.camera_rate_hz / every as f64).max(1.0);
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
        "{:<6} {:>14} {:>12} {:>12} {:>10} {:>6}",
        "robot", "containment mm", "hull entry s", "final |e| px", "σ px", "lost"
    );
    for f in &report.followers {
        println!(
            "{:<6} {:>14.4} {:>12} {:>12.4} {:>10.3} {:>6}",
            f.id,
            f.final_containment_error_m * 1e3,
            f.hull_entry_time_s.map_or("never".into(), |t| format!("{t:.3}")),
            f.final_image_error_px,
            f.final_sigma_px,
            f.lost_measurements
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

fn check(args: CheckArgs) -> Result<()> {
    let sc = Scenario::load(&args.scenario)?;
    let m = sc.followers.len();
    println!(
        "scenario `{}` is valid: {} followers, {} leaders, {} edges",
        sc.name,
        m,
        sc.leaders.len(),
        (0..m).map(|i| sc.graph.neighbours(i).count()).sum::<usize>()
    );
    println!("\ninteraction graph (follower ← what it observes, weight a_ij):");
    for (i, f) in sc.followers.iter().enumerate() {
        let seen: Vec<String> = sc
            .graph
            .neighbours(i)
            .map(|(j, w)| format!("{} ({w})", sc.robot_id(j)))
            .collect();
        println!("  {:<6} ← {}", f.id, seen.join(", "));
    }
    let (l1, _) = sc.graph.partition();
    let eig = l1.complex_eigenvalues();
    let min_re = eig.iter().map(|c| c.re).fold(f64::INFINITY, f64::min);
    println!(
        "\nL1 ({m}×{m}) eigenvalue real parts ≥ {min_re:.4} > 0: every follower has a leader path (Lemma 1){}",
        if l1 == l1.transpose() {
            "; L1 is symmetric positive definite"
        } else {
            ""
        }
    );
    let w = sc.graph.containment_weights();
    let leader_ids: Vec<&str> = sc.leaders.iter().map(|l| l.id.as_str()).collect();
    println!("\ncontainment weights −L1⁻¹L2 (rows sum to 1):");
    println!(
        "  {:<6} {}",
        "",
        leader_ids.iter().map(|id| format!("{id:>9}")).collect::<String>()
    );
    for (i, f) in sc.followers.iter().enumerate() {
        let row: String = (0..sc.leaders.len()).map(|j| format!("{:>9.5}", w[(i, j)])).collect();
        println!("  {:<6} {row}", f.id);
    }
    let md = sc.desired_features(&sc.stereo());
    println!(
        "\ndesired features m_d = (x1, y, σ) = ({:.3}, {:.3}, {:.3}) px",
        md[0], md[1], md[2]
    );
    println!("\nat t = 0 (exact projection of the marker centres):");
    let stereo = sc.stereo();
    for (i, f) in sc.followers.iter().enumerate() {
        let cam = kinematics::left_camera_pose(&sc.arm, &sc.mount, &f.base, &f.q0);
        for (j, _) in sc.graph.neighbours(i) {
            let p = if j < m {
                kinematics::tip(&sc.arm, &sc.followers[j].base, &sc.followers[j].q0)
            } else {
                sc.leaders[j - m].trajectory.tip(0.0)
            };
            let p = nalgebra::Vector3::new(p[0], p[1], sc.marker.height);
            let status = match project_stereo(&sc.intrinsics, &stereo, &cam, &p) {
                Ok(o) => format!(
                    "u_L = {:7.2}, u_R = {:7.2}, v = {:7.2}, σ = {:6.2} px",
                    o.x1 + sc.intrinsics.cx,
                    o.x2 + sc.intrinsics.cx,
                    o.y + sc.intrinsics.cy,
                    o.sigma()
                ),
                Err(why) => format!("NOT SEEN: {why}"),
            };
            println!("  {:<6} sees {:<6} {status}", f.id, sc.robot_id(j));
        }
    }
    Ok(())
}

fn render(args: RenderArgs) -> Result<()> {
    let mut sc = Scenario::load(&args.scenario)?;
    if let Some(msaa) = args.msaa {
        if !matches!(msaa, 1 | 4 | 8) {
            return Err(bad_input(format!("--msaa must be 1, 4 or 8, got {msaa}")));
        }
        sc.render.msaa = msaa;
    }
    if !(args.t.is_finite() && args.t >= 0.0) {
        return Err(bad_input(format!("--t must be a finite time ≥ 0, got {}", args.t)));
    }
    render::check_distinct_colours(&sc)?;
    let world = sim::world_at(&sc, args.t)?;
    let ctx = GpuContext::new()?;
    if !args.quiet {
        let a = ctx.adapter_info();
        eprintln!("adapter: {} ({})", a.name, a.backend);
    }
    let frame = render::render_frame(&ctx, &sc, &world)?;
    let owns = |name: &str| {
        name == "features.json" || name == "overview.png" || name.ends_with("_left.png") || name.ends_with("_right.png")
    };
    prepare_output_dir(&args.out, &owns, args.force)?;
    for (i, f) in sc.followers.iter().enumerate() {
        for (k, side) in ["left", "right"].into_iter().enumerate() {
            write_png(&args.out.join(format!("{}_{side}.png", f.id)), &frame.views[2 * i + k])?;
        }
    }
    write_png(&args.out.join("overview.png"), &frame.overview)?;
    let mut features = render::ground_truth(&sc, &world);
    render::add_extracted(&sc, &mut features, &frame.views);
    write_atomic(&args.out.join("features.json"), |w| {
        serde_json::to_writer_pretty(
            &mut *w,
            &serde_json::json!({
                "scenario": sc.name,
                "t": args.t,
                "adapter": ctx.adapter_info(),
                "width": sc.intrinsics.width,
                "height": sc.intrinsics.height,
                "views": features,
            }),
        )?;
        writeln!(w)
    })?;
    if !args.quiet {
        println!(
            "{} views of {}×{} and an overview of {}×{} at t = {} s in {}",
            frame.views.len(),
            sc.intrinsics.width,
            sc.intrinsics.height,
            sc.render.overview_width,
            sc.render.overview_height,
            args.t,
            args.out.display()
        );
    }
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    for (flag, t) in [
        ("--rendered-seconds", args.rendered_seconds),
        ("--analytic-seconds", args.analytic_seconds),
    ] {
        if !(t.is_finite() && t >= 0.01) {
            return Err(bad_input(format!("{flag} must be a finite time ≥ 0.01 s, got {t}")));
        }
    }
    if args.render_frames == 0 {
        return Err(bad_input("--render-frames must be at least 1".into()));
    }
    let params = stereoservo::bench::BenchParams {
        rendered_seconds: args.rendered_seconds,
        analytic_seconds: args.analytic_seconds,
        render_frames: args.render_frames,
    };
    let report = stereoservo::bench::run_bench(&params, &|what| eprintln!("measuring: {what}"))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("plain numbers serialise")
        );
    } else {
        println!("{}", report.to_text());
    }
    Ok(())
}

fn sweep(args: SweepArgs) -> Result<()> {
    use stereoservo::sweep::{self as sw, NoiseKind, SweepSpec};
    if let Some(SweepAction::Merge { inputs, out, force }) = args.action {
        let files = inputs
            .iter()
            .map(|p| Ok((p.clone(), sw::read_csv(p)?)))
            .collect::<stereoservo::Result<Vec<_>>>()?;
        let rows = sw::merge(&files)?;
        prepare_output_dir(&out, &|n| n == "sweep.csv" || n == "sweep.png", force)?;
        let csv = sw::to_csv(&rows);
        write_atomic(&out.join("sweep.csv"), |w| w.write_all(csv.as_bytes()))?;
        sw::plot(&out.join("sweep.png"), &rows)?;
        println!(
            "{} rows from {} files → {}",
            rows.len(),
            files.len(),
            out.join("sweep.csv").display()
        );
        return Ok(());
    }
    let (kind, levels) = match (&args.noise_px, &args.pixel_sigma) {
        (Some(l), None) => (NoiseKind::CentroidPx, l.clone()),
        (None, Some(l)) => (NoiseKind::PixelSigma, l.clone()),
        _ => return Err(bad_input("give exactly one of --noise-px and --pixel-sigma".into())),
    };
    let flag = if kind == NoiseKind::CentroidPx {
        "--noise-px"
    } else {
        "--pixel-sigma"
    };
    if levels.is_empty() || levels.iter().any(|l| !(l.is_finite() && *l >= 0.0)) {
        return Err(bad_input(format!(
            "{flag} levels must be finite numbers ≥ 0, got {levels:?}"
        )));
    }
    if args.seeds == 0 {
        return Err(bad_input("--seeds must be at least 1".into()));
    }
    if kind == NoiseKind::PixelSigma && args.measure == Measure::Analytic {
        return Err(bad_input(
            "--pixel-sigma acts on rendered images: use --measure rendered".into(),
        ));
    }
    let shard = match &args.shard {
        None => None,
        Some(text) => {
            let parsed = text
                .split_once('/')
                .and_then(|(i, n)| Some((i.trim().parse::<usize>().ok()?, n.trim().parse::<usize>().ok()?)));
            match parsed {
                Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Some((i, n)),
                _ => return Err(bad_input(format!("--shard {text:?}: expected i/n with 1 ≤ i ≤ n"))),
            }
        }
    };
    let mut scenario = Scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        scenario.set_duration(d)?;
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let spec = SweepSpec {
        kind,
        levels,
        seeds: args.seeds,
        shard,
        rendered: args.measure == Measure::Rendered,
        jobs: jobs.max(1),
    };
    // Shards of one sweep share a directory: each owns only its own files.
    let name = match shard {
        Some((i, n)) => format!("sweep_shard_{i}_of_{n}"),
        None => "sweep".into(),
    };
    let (csv_name, png_name) = (format!("{name}.csv"), format!("{name}.png"));
    prepare_output_dir(&args.out, &|n| n == csv_name || n == png_name, args.force)?;
    let quiet = args.quiet;
    let total = spec.grid(scenario.seed).len();
    let bar = (!quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {msg}  ETA {eta}")
                .expect("a valid template"),
        );
        bar
    });
    let rows = stereoservo::sweep::run_sweep(&scenario, &spec, &|done, total, row| {
        let line = format!(
            "[{done}/{total}] {} = {} seed {}: max containment {:.3} mm, {:.1} s wall{}",
            kind.column(),
            row.level,
            row.seed,
            row.max_final_containment_error_m * 1e3,
            row.wall_s,
            if row.status == "ok" {
                String::new()
            } else {
                format!(" ({})", row.status)
            }
        );
        match &bar {
            Some(b) => {
                b.set_position(done as u64);
                b.set_message(format!("last: {} = {} seed {}", kind.column(), row.level, row.seed));
                log::info!("{line}");
            }
            None if !quiet => eprintln!("{line}"),
            None => {}
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let csv = sw::to_csv(&rows);
    write_atomic(&args.out.join(format!("{name}.csv")), |w| w.write_all(csv.as_bytes()))?;
    sw::plot(&args.out.join(format!("{name}.png")), &rows)?;
    if !quiet {
        println!(
            "{} runs → {}",
            rows.len(),
            args.out.join(format!("{name}.csv")).display()
        );
    }
    Ok(())
}
