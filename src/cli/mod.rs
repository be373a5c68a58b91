//! Command line (docs/design.md §5), one file per command. Two stages, as
//! ripgrep: clap parses raw arguments, then they become a validated
//! scenario (the file, then every `--set` and shorthand flag applied to
//! its source and the whole checked again) before any work starts.
//! Everything here returns `anyhow`; the exit code comes from the library
//! error inside it.

mod bench;
mod check;
mod render;
mod run;
mod sweep;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};

use stereoservo::Error;
use stereoservo::scenario::{Override, Scenario};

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
    Run(run::RunArgs),
    /// Validate a scenario and print the graph analysis and containment weights.
    Check(check::CheckArgs),
    /// Render one stereo frame per follower and the overview at a time of an analytic run.
    Render(render::RenderArgs),
    /// Run the scenario over a grid of keys × seeds; sweep.csv and sweep.png.
    Sweep(sweep::SweepArgs),
    /// One run of a sweep in a process of its own (what `sweep` starts for
    /// each run): the scenario's TOML on stdin, its row on stdout.
    #[command(hide = true)]
    SweepPoint(sweep::PointArgs),
    /// Throughput on this machine: rendering, extraction, analytic and rendered closed loops.
    Bench(bench::BenchArgs),
    /// Make a killed run's outputs readable: run.mcap rebuilt from the
    /// whole chunks on disk, timeseries.csv to its last whole row, a
    /// summary.json with "status": "interrupted".
    Recover {
        /// The killed run's output directory.
        dir: PathBuf,
    },
    /// Print every scenario key: its type, default, unit, what it accepts
    /// and what it does.
    Keys {
        /// As the Markdown tables of docs/scenario.md.
        #[arg(long)]
        markdown: bool,
    },
    /// Redraw a finished run's figures (DIR/plots/) from its timeseries.csv.
    Plot {
        /// The run's output directory.
        dir: PathBuf,
    },
}

/// Which scenario, and what to change in it.
#[derive(Debug, Clone, Args)]
struct ScenarioArgs {
    /// Scenario file, or the name of a built-in scenario.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// Set a scenario key (dotted, a TOML value), as in the file:
    /// `--set noise.latency_frames=2 --set render.extract=gpu`.
    /// Repeatable; applied in order, after the shorthand flags.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl Default for ScenarioArgs {
    fn default() -> Self {
        Self {
            scenario: "paper".into(),
            set: Vec::new(),
        }
    }
}

impl ScenarioArgs {
    /// The scenario with `shorthands` (flags that stand for one key), then
    /// every `--set`, applied and the whole validated.
    fn load(&self, shorthands: Vec<Override>) -> Result<Scenario> {
        let base = Scenario::load(&self.scenario)?;
        let mut overrides = shorthands;
        for arg in &self.set {
            overrides.push(Override::parse_set(arg)?);
        }
        Ok(base.with_overrides(&overrides)?)
    }
}

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    run::install_interrupt_handler();
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(run::RunArgs::default())) {
        Command::Run(args) => run::run(args),
        Command::Check(args) => check::check(args),
        Command::Render(args) => render::render(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::SweepPoint(args) => sweep::sweep_point(args),
        Command::Bench(args) => bench::bench(args),
        Command::Recover { dir } => stereoservo::record::recover::recover(&dir)
            .map(|r| {
                let mcap = match (r.mcap_messages, r.mcap_last_s) {
                    (Some(n), Some(t)) => format!("run.mcap: {n} messages to t = {t:.3} s"),
                    (Some(n), None) => format!("run.mcap: {n} messages"),
                    _ => "no run.mcap".into(),
                };
                let csv = match (r.rows, r.last_row_s) {
                    (Some(n), Some(t)) => format!("timeseries.csv: {n} rows to t = {t:.3} s"),
                    (Some(n), None) => format!("timeseries.csv: {n} rows"),
                    _ => "no timeseries.csv".into(),
                };
                println!("{}: {mcap}; {csv}; summary.json says interrupted", dir.display());
            })
            .map_err(Into::into),
        Command::Keys { markdown } => {
            use stereoservo::scenario::keys;
            print!("{}", if markdown { keys::markdown() } else { keys::plain() });
            Ok(())
        }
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

/// A command-line value the scenario does not cover, refused (exit 2).
fn bad_input(message: String) -> anyhow::Error {
    Error::Unsupported(message).into()
}
