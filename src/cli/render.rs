//! `stereoservo render`: every follower's left and right view and an
//! overview at time T of an analytic run, with features.json.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use stereoservo::record::features::write_features;
use stereoservo::record::png::write_png;
use stereoservo::record::prepare_output_dir;
use stereoservo::render::{self, GpuContext};
use stereoservo::rendered::adapter_info;
use stereoservo::scenario::Override;
use stereoservo::sim;

use super::{ScenarioArgs, bad_input};

#[derive(Debug, Args)]
pub(super) struct RenderArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Simulated time of the frame, s (the state of an analytic run then).
    #[arg(long, default_value_t = 0.0)]
    t: f64,
    /// Output directory.
    #[arg(long, default_value = "out/render")]
    out: PathBuf,
    /// Samples per pixel (1, 4 or 8): `--set render.msaa=N`.
    #[arg(long)]
    msaa: Option<u32>,
    /// Replace the images and features.json of an earlier render in --out.
    #[arg(long)]
    force: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

/// What `render` writes into its output directory.
fn render_owns(name: &str) -> bool {
    name == "features.json" || name == "overview.png" || name.ends_with("_left.png") || name.ends_with("_right.png")
}

pub(super) fn render(args: RenderArgs) -> Result<()> {
    let shorthands = args
        .msaa
        .map(|n| Override::flag("--msaa", "render.msaa", i64::from(n)))
        .into_iter()
        .collect();
    let sc = args.scenario.load(shorthands)?;
    if !(args.t.is_finite() && args.t >= 0.0) {
        return Err(bad_input(format!("--t must be a finite time ≥ 0, got {}", args.t)));
    }
    render::check_distinct_colours(&sc)?;
    let world = sim::world_at(&sc, args.t)?;
    let ctx = GpuContext::new()?;
    let adapter = adapter_info(&ctx);
    if !args.quiet {
        eprintln!("adapter: {} ({})", adapter.name, adapter.backend);
    }
    let frame = render::render_frame(&ctx, &sc, &world)?;
    prepare_output_dir(&args.out, &render_owns, args.force)?;
    for (i, f) in sc.followers().iter().enumerate() {
        for (k, side) in ["left", "right"].into_iter().enumerate() {
            write_png(&args.out.join(format!("{}_{side}.png", f.id)), &frame.views[2 * i + k])?;
        }
    }
    write_png(&args.out.join("overview.png"), &frame.overview)?;
    write_features(
        &args.out.join("features.json"),
        &sc,
        &world,
        args.t,
        &adapter,
        &frame.views,
    )?;
    if !args.quiet {
        let (intr, opts) = (sc.intrinsics(), sc.render());
        println!(
            "{} views of {}×{} and an overview of {}×{} at t = {} s in {}",
            frame.views.len(),
            intr.width,
            intr.height,
            opts.overview_width,
            opts.overview_height,
            args.t,
            args.out.display()
        );
    }
    Ok(())
}
