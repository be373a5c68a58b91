//! Issue 28: twice in the round before it, a rendered sweep with `--jobs 2`
//! died of a signal with nothing on stderr (about one sweep in ten),
//! suspected in GPU context creation or teardown on two threads at once.
//! The command line now runs each run of a sweep in a process of its own;
//! this is the in-process case (Python's `sweep`, `run_sweep`): hundreds of
//! short rendered runs on two threads, each creating and dropping its own
//! context. A crash kills the test binary, which is the reproduction.
//!
//!   cargo test --release --test gpu -- --ignored hundreds_of_short_rendered_runs

use stereoservo::Scenario;
use stereoservo::sweep::{Axis, SweepSpec, run_sweep};

#[test]
#[ignore = "a stress test of about two minutes on llvmpipe: cargo test --release --test gpu -- --ignored"]
fn hundreds_of_short_rendered_runs_on_two_threads_all_finish() {
    if crate::common::gpu().is_none() {
        return;
    }
    let runs: u64 = std::env::var("STRESS_RUNS")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(400);
    let sc = Scenario::paper().with_set("duration", "0.05").unwrap();
    let spec = SweepSpec {
        axes: vec![Axis::parse("noise.centroid_sigma_px=0,0.5").unwrap()],
        seeds: runs / 2,
        shard: None,
        rendered: true,
        jobs: 2,
    };
    let rows = run_sweep(&sc, &spec, &|_, _, _| {}).unwrap();
    assert_eq!(rows.len() as u64, runs);
    let failed: Vec<_> = rows.iter().filter(|r| r.status != "ok").collect();
    assert!(
        failed.is_empty(),
        "{} of {runs} runs failed: {:?}",
        failed.len(),
        failed[0].status
    );
}
