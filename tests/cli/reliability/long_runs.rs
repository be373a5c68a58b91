//! Long runs: memory stays flat over ten simulated minutes.

use crate::common::{self, stderr, stereoservo, summary};

#[test]
#[ignore = "32 min on a 2-core machine (0.31× real time): cargo test --release --test cli -- --ignored ten_minute"]
fn a_ten_minute_rendered_run_keeps_its_memory_flat() {
    // 600 s simulated at 100 Hz, rendered, with run.mcap: summary.json's
    // memory samples (every simulated minute) must not grow after the
    // first minute beyond what allocator noise explains.
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long");
    let o = stereoservo(&["run", "--duration", "600", "--quiet", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let samples = s["memory"].as_array().unwrap();
    let at = |t: f64| {
        samples
            .iter()
            .find(|m| m["t_s"].as_f64().unwrap() >= t - 1e-6)
            .unwrap_or_else(|| panic!("no memory sample at {t} s: {samples:?}"))
    };
    let (one, five, ten) = (at(60.0), at(300.0), at(600.0));
    eprintln!(
        "peak RSS at 1 / 5 / 10 min: {:.1} / {:.1} / {:.1} MB",
        one["peak_rss_mb"], five["peak_rss_mb"], ten["peak_rss_mb"]
    );
    let (rss1, rss10) = (one["rss_mb"].as_f64().unwrap(), ten["rss_mb"].as_f64().unwrap());
    assert!(rss10 < rss1 * 1.05 + 16.0, "RSS grew from {rss1} MB to {rss10} MB");
    assert!(ten["peak_rss_mb"].as_f64().unwrap() < one["peak_rss_mb"].as_f64().unwrap() * 1.05 + 16.0);
}
