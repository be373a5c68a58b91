//! `stereoservo sweep`: the scenario over noise levels × seeds in
//! parallel (`stereoservo::sweep`), sharded for job arrays, and `sweep
//! merge` to join the shards.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};

use stereoservo::record::{prepare_output_dir, write_atomic};
use stereoservo::scenario::Override;
use stereoservo::sweep::{self as sw, NoiseKind, SweepSpec};

use super::{Measure, ScenarioArgs, bad_input};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
#[command(group(clap::ArgGroup::new("noise").required(true).args(["noise_px", "pixel_sigma"])))]
pub(super) struct SweepArgs {
    #[command(subcommand)]
    action: Option<SweepAction>,
    #[command(flatten)]
    scenario: ScenarioArgs,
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

fn merge(inputs: &[PathBuf], out: &std::path::Path, force: bool) -> Result<()> {
    let files = inputs
        .iter()
        .map(|p| Ok((p.clone(), sw::read_csv(p)?)))
        .collect::<stereoservo::Result<Vec<_>>>()?;
    let rows = sw::merge(&files)?;
    prepare_output_dir(out, &|n| n == "sweep.csv" || n == "sweep.png", force)?;
    let csv = sw::to_csv(&rows);
    write_atomic(&out.join("sweep.csv"), |w| w.write_all(csv.as_bytes()))?;
    sw::plot(&out.join("sweep.png"), &rows)?;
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
    let (kind, levels) = match (&args.noise_px, &args.pixel_sigma) {
        (Some(l), None) => (NoiseKind::CentroidPx, l.clone()),
        (None, Some(l)) => (NoiseKind::PixelSigma, l.clone()),
        _ => return Err(bad_input("give exactly one of --noise-px and --pixel-sigma".into())),
    };
    if levels.is_empty() || levels.iter().any(|l| !(l.is_finite() && *l >= 0.0)) {
        return Err(bad_input(format!(
            "{} levels must be finite numbers ≥ 0, got {levels:?}",
            kind.flag()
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
    let total = spec.grid(scenario.seed()).len();
    let bar = (!quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {msg}  ETA {eta}")
                .expect("a valid template"),
        );
        bar
    });
    let rows = sw::run_sweep(&scenario, &spec, &|done, total, row| {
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
    write_atomic(&args.out.join(&csv_name), |w| w.write_all(csv.as_bytes()))?;
    sw::plot(&args.out.join(&png_name), &rows)?;
    if !quiet {
        println!("{} runs → {}", rows.len(), args.out.join(&csv_name).display());
    }
    Ok(())
}
