//! `stereoservo bench`: the throughput figures of this machine and adapter
//! (`stereoservo::bench`), as text or one JSON object.

use anyhow::Result;
use clap::Args;

use super::bad_input;

#[derive(Debug, Args)]
pub(super) struct BenchArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Simulated seconds of each rendered closed loop.
    #[arg(long, default_value_t = 2.0, value_name = "T")]
    rendered_seconds: f64,
    /// Simulated seconds of the analytic closed loop.
    #[arg(long, default_value_t = 20.0, value_name = "T")]
    analytic_seconds: f64,
    /// Runs of each rendered closed loop (roi on and off alternating): the
    /// figures are medians.
    #[arg(long, default_value_t = 5, value_name = "N")]
    repeats: usize,
    /// Frames (of 8 views) rendered for each rendering figure.
    #[arg(long, default_value_t = 60, value_name = "N")]
    render_frames: usize,
}

pub(super) fn bench(args: BenchArgs) -> Result<()> {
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
    if args.repeats == 0 || args.repeats > 100 {
        return Err(bad_input(format!("--repeats must be in 1..=100, got {}", args.repeats)));
    }
    let params = stereoservo::bench::BenchParams {
        rendered_seconds: args.rendered_seconds,
        analytic_seconds: args.analytic_seconds,
        render_frames: args.render_frames,
        rendered_repeats: args.repeats,
    };
    let report = stereoservo::bench::run_bench(&params, &|what| eprintln!("measuring: {what}"))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report.to_json()).expect("plain numbers serialise")
        );
    } else {
        println!("{}", report.to_text());
    }
    Ok(())
}
