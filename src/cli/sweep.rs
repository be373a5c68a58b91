//! `stereoservo sweep`: the scenario over the product of `--vary` axes ×
//! seeds in parallel (`stereoservo::sweep`), sharded for job arrays, and
//! `sweep merge` to join the shards.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};

use stereoservo::job::MeasureKind;
use stereoservo::record::{prepare_output_dir, write_atomic};
use stereoservo::scenario::Override;
use stereoservo::sweep::{self as sw, Axis, SweepSpec};

use super::{ScenarioArgs, bad_input};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
#[command(group(clap::ArgGroup::new("axes").required(true).multiple(true).args(["vary", "noise_px", "pixel_sigma"])))]
pub(super) struct SweepArgs {
    #[command(subcommand)]
    action: Option<SweepAction>,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// An axis: a scenario key and its values as TOML literals,
    /// comma-separated (`--vary noise.latency_frames=0,1,2`). Repeatable:
    /// the grid is the product of the axes, the first outermost.
    #[arg(long, value_name = "KEY=V1,V2,…")]
    vary: Vec<String>,
    /// Centroid jitter levels, px (`--vary noise.centroid_sigma_px=LIST`).
    #[arg(long, value_name = "LIST")]
    noise_px: Option<String>,
    /// Image noise levels, grey levels (`--vary noise.pixel_sigma=LIST`).
    #[arg(long, value_name = "LIST")]
    pixel_sigma: Option<String>,
    /// Seeds per level: the scenario's seed, seed + 1, …
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// How followers measure their neighbours.
    #[arg(long, value_enum, default_value_t = MeasureKind::Rendered)]
    measure: MeasureKind,
    /// Override the scenario's duration, s: `--set duration=T`.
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
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Go on with the sweep in --out (killed, crashed or preempted): run
    /// only the points and seeds its sweep.csv does not hold yet. Refused,
    /// naming what differs, unless the arguments are the ones it was
    /// started with; with nothing to resume in --out, a new sweep.
    #[arg(long)]
    resume: bool,
    /// Times a run whose process crashed (a signal, an abort, an
    /// out-of-memory kill) is run again before its row says `crashed`.
    #[arg(long, default_value_t = 1)]
    retries: usize,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

/// `sweep-point`: one run of a sweep in a process of its own.
#[derive(Debug, Args)]
pub(super) struct PointArgs {
    /// How followers measure their neighbours.
    #[arg(long, value_enum)]
    measure: MeasureKind,
    /// What errors call the scenario's source.
    #[arg(long)]
    label: String,
}

/// A test hook: a `sweep-point` whose scenario has this seed aborts, as a
/// crash in the run would (tests/cli/sweep.rs).
const ABORT_SEED_HOOK: &str = "STEREOSERVO_TEST_ABORT_SEED";

/// `sweep-point`: reads the scenario's TOML from stdin, runs it and
/// prints its status and metrics as a one-row sweep.csv over no keys.
pub(super) fn sweep_point(args: PointArgs) -> Result<()> {
    let mut text = String::new();
    std::io::Read::read_to_string(&mut std::io::stdin(), &mut text)?;
    let scenario = stereoservo::scenario::Scenario::from_toml(&text, &args.label)?;
    if std::env::var(ABORT_SEED_HOOK).ok().and_then(|s| s.parse::<u64>().ok()) == Some(scenario.seed()) {
        std::process::abort();
    }
    let (status, metrics) = sw::run_point(&scenario, args.measure == MeasureKind::Rendered);
    print!("{}", sw::point_csv(scenario.seed(), &status, &metrics));
    Ok(())
}

/// How a worker process died, in a few words: the signal's name, or its
/// exit code and the last line it wrote to stderr.
fn how_it_died(status: std::process::ExitStatus, stderr: &[u8]) -> String {
    use std::os::unix::process::ExitStatusExt as _;
    if let Some(signal) = status.signal() {
        let name = match signal {
            4 => "SIGILL".to_string(),
            6 => "SIGABRT".to_string(),
            7 => "SIGBUS".to_string(),
            8 => "SIGFPE".to_string(),
            9 => "SIGKILL".to_string(),
            11 => "SIGSEGV".to_string(),
            15 => "SIGTERM".to_string(),
            n => format!("signal {n}"),
        };
        return name;
    }
    let last = String::from_utf8_lossy(stderr)
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .trim()
        .to_string();
    format!("exit {}: {last}", status.code().unwrap_or(-1))
}

/// One run of the sweep in a child process of this binary, so that a
/// crash (a segfault in a driver, an abort, an out-of-memory kill) loses
/// that run alone: its (status, metrics), or how the process died.
fn run_in_child(
    exe: &std::path::Path,
    scenario: &stereoservo::scenario::Scenario,
    rendered: bool,
) -> std::result::Result<(String, sw::RunMetrics), String> {
    use std::io::Write as _;
    use std::process::{Command, Stdio};
    let mut child = Command::new(exe)
        .args([
            "sweep-point",
            "--measure",
            if rendered { "rendered" } else { "analytic" },
        ])
        .args(["--label", scenario.source_label()])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("could not start {}: {e}", exe.display()))?;
    // The child reads all of stdin before it runs; dropping the pipe ends it.
    let fed = child
        .stdin
        .take()
        .expect("stdin is piped")
        .write_all(scenario.to_toml().as_bytes());
    let out = child.wait_with_output().map_err(|e| format!("lost the worker: {e}"))?;
    if !out.status.success() {
        return Err(how_it_died(out.status, &out.stderr));
    }
    fed.map_err(|e| format!("could not hand the worker its scenario: {e}"))?;
    sw::read_point_csv(&String::from_utf8_lossy(&out.stdout)).map_err(|e| format!("unreadable worker output: {e}"))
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

/// `NAME.csv`, `NAME_summary.csv` and `NAME.png` in `out`.
fn write_outputs(out: &std::path::Path, name: &str, keys: &[String], rows: &[sw::SweepRow]) -> Result<()> {
    let csv = sw::to_csv(keys, rows);
    write_atomic(&out.join(format!("{name}.csv")), |w| w.write_all(csv.as_bytes()))?;
    let summary = sw::summary_csv(keys, &sw::summarise(rows));
    write_atomic(&out.join(format!("{name}_summary.csv")), |w| {
        w.write_all(summary.as_bytes())
    })?;
    sw::plot(&out.join(format!("{name}.png")), keys, rows)?;
    Ok(())
}

fn merge(inputs: &[PathBuf], out: &std::path::Path, force: bool) -> Result<()> {
    let files = inputs
        .iter()
        .map(|p| {
            let (keys, rows) = sw::read_csv(p)?;
            Ok((p.clone(), keys, rows))
        })
        .collect::<stereoservo::Result<Vec<_>>>()?;
    let (keys, rows) = sw::merge(&files)?;
    prepare_output_dir(
        out,
        &|n| n == "sweep.csv" || n == "sweep_summary.csv" || n == "sweep.png",
        force,
    )?;
    write_outputs(out, "sweep", &keys, &rows)?;
    println!(
        "{} rows from {} files → {}",
        rows.len(),
        files.len(),
        out.join("sweep.csv").display()
    );
    Ok(())
}

/// `--shard i/n`, checked.
fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse::<usize>().ok()?, n.trim().parse::<usize>().ok()?)));
    match parsed {
        Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Ok((i, n)),
        _ => Err(bad_input(format!("--shard {text:?}: expected i/n with 1 ≤ i ≤ n"))),
    }
}

pub(super) fn sweep(args: SweepArgs) -> Result<()> {
    if let Some(SweepAction::Merge { inputs, out, force }) = &args.action {
        return merge(inputs, out, *force);
    }
    let mut axes = Vec::new();
    for (flag, key, list) in [
        ("--noise-px", "noise.centroid_sigma_px", &args.noise_px),
        ("--pixel-sigma", "noise.pixel_sigma", &args.pixel_sigma),
    ] {
        if let Some(list) = list {
            let axis = Axis::parse(&format!("{key}={list}"))
                .map_err(|_| bad_input(format!("{flag} {list}: expected comma-separated levels, e.g. 0,0.5,1")))?;
            axes.push(axis);
        }
    }
    for arg in &args.vary {
        axes.push(Axis::parse(arg)?);
    }
    if let Some((a, b)) = axes
        .iter()
        .enumerate()
        .find_map(|(i, a)| axes[i + 1..].iter().find(|b| b.key == a.key).map(|b| (a, b)))
    {
        return Err(bad_input(format!(
            "`{}` is varied twice ({} and {}): give it one axis",
            a.key,
            a.values.join(","),
            b.values.join(",")
        )));
    }
    if args.seeds == 0 {
        return Err(bad_input("--seeds must be at least 1".into()));
    }
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let shorthands = args
        .duration
        .map(|d| Override::flag("--duration", "duration", d))
        .into_iter()
        .collect();
    let scenario = args.scenario.load(shorthands)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let spec = SweepSpec {
        axes,
        seeds: args.seeds,
        shard,
        rendered: args.measure == MeasureKind::Rendered,
        jobs: jobs.max(1),
    };
    // Every point validated before anything runs or is written.
    spec.check(&scenario)?;
    let keys: Vec<String> = spec.axes.iter().map(|a| a.key.clone()).collect();
    // Shards of one sweep share a directory: each owns only its own files.
    let name = match shard {
        Some((i, n)) => format!("sweep_shard_{i}_of_{n}"),
        None => "sweep".into(),
    };
    let started = sw::StartedWith::of(&scenario, &spec);
    // Rows land in the CSV as runs finish; the spec beside it tells a
    // resumed sweep from another.
    let (files, done) = sw::SweepFiles::open(&args.out, &name, &keys, &started, args.resume, args.force)?;
    let csv_path = files.csv_path();
    if args.resume && !args.quiet && !done.is_empty() {
        eprintln!("resuming {}: {} runs already done", csv_path.display(), done.len());
    }
    let append_failed: std::sync::Mutex<Option<stereoservo::Error>> = std::sync::Mutex::new(None);
    let quiet = args.quiet;
    let total = spec.grid(scenario.seed()).len().saturating_sub(done.len());
    let bar = (!quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {msg}  ETA {eta}")
                .expect("a valid template"),
        );
        bar
    });
    let point = |row: &sw::SweepRow| {
        keys.iter()
            .zip(&row.values)
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let exe = std::env::current_exe()?;
    let retries = args.retries;
    let runner = |sc: &stereoservo::scenario::Scenario, point: &sw::GridPoint| {
        let started = std::time::Instant::now();
        let mut attempt = 0;
        loop {
            match run_in_child(&exe, sc, spec.rendered) {
                Ok((status, metrics)) => {
                    return sw::row_of(point, status, metrics, started.elapsed().as_secs_f64(), String::new());
                }
                Err(died) if attempt < retries => {
                    attempt += 1;
                    log::warn!(
                        "seed {} crashed ({died}); running it again ({attempt} of {retries})",
                        point.seed
                    );
                }
                Err(died) => {
                    return sw::row_of(
                        point,
                        "crashed".into(),
                        sw::RunMetrics::default(),
                        started.elapsed().as_secs_f64(),
                        died,
                    );
                }
            }
        }
    };
    // Crashed runs of an earlier, interrupted try are run again.
    let done: Vec<sw::SweepRow> = done.into_iter().filter(|r| r.status != "crashed").collect();
    let rows = sw::run_sweep_with(&scenario, &spec, &done, &runner, &|done, total, row| {
        if let Err(e) = files.append(row) {
            append_failed.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(e);
        }
        let line = format!(
            "[{done}/{total}] {} seed {}: steady containment RMS {:.3} mm (worst follower), {:.1} s wall{}",
            point(row),
            row.seed,
            row.metrics.max_steady_containment_rms_m * 1e3,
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
                b.set_message(format!("last: {} seed {}", point(row), row.seed));
                log::info!("{line}");
            }
            None if !quiet => eprintln!("{line}"),
            None => {}
        }
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(e) = append_failed.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e.into());
    }
    files.finish(&rows)?;
    let crashed: Vec<&sw::SweepRow> = rows.iter().filter(|r| r.status == "crashed").collect();
    if !crashed.is_empty() {
        let which: Vec<String> = crashed
            .iter()
            .map(|r| format!("{} seed {} ({})", point(r), r.seed, r.signal))
            .collect();
        anyhow::bail!(
            "{} of {} runs crashed ({}): {}; their rows in {} say `crashed` (`sweep --resume` runs them again)",
            crashed.len(),
            rows.len(),
            match retries {
                0 => "not retried".to_string(),
                1 => "each also on its retry".to_string(),
                n => format!("each also on its {n} retries"),
            },
            which.join("; "),
            csv_path.display()
        );
    }
    if !quiet {
        println!(
            "{} runs → {} (per point: {})",
            rows.len(),
            csv_path.display(),
            format_args!("{name}_summary.csv")
        );
    }
    Ok(())
}
