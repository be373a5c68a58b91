//! Golden images: the `paper` scenario at t = 0 and t = 5 s (analytic run),
//! every follower's two views and the overview, against the references in
//! golden_images/. `BLESS=1 cargo test --release --test gpu golden` rewrites
//! them; a missing reference fails. On a mismatch the test writes
//! `<name>-actual.png` and `<name>-diff.png` beside the reference.

use std::path::{Path, PathBuf};

use stereoservo::Scenario;
use stereoservo::record::png::{read_png, write_png};
use stereoservo::render::render_frame;
use stereoservo::vision::image::Image;

use crate::common;

/// Mean absolute difference over all RGB values, grey levels. Mesa's
/// llvmpipe renders the same frame bit for bit on every run; another
/// driver or Mesa version may shade the lit links differently by a level
/// and rasterise a few edge pixels the other way, which moves the mean by
/// well under 0.1.
const MEAN_MAX: f64 = 0.1;
/// 99th percentile of the absolute differences, grey levels: per-fragment
/// lighting in f32 rounds to ±1 level differently across drivers.
const P99_MAX: f64 = 2.0;
/// Pixels allowed to differ by more than 32 levels in any channel: edge
/// pixels whose coverage flips under another rasteriser. A marker moved by
/// half a pixel changes about 2 × its diameter × ½ ≈ 20 such pixels, so a
/// real geometric change shows up here even when the mean does not move.
const CHANGED_MAX: usize = 24;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("golden_images")
}

struct Stats {
    mean: f64,
    p99: f64,
    changed: usize,
}

fn compare(a: &Image, b: &Image) -> Stats {
    let mut diffs: Vec<u8> = Vec::with_capacity(3 * a.rgba.len() / 4);
    let mut changed = 0;
    for (pa, pb) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
        let d: Vec<u8> = (0..3).map(|k| pa[k].abs_diff(pb[k])).collect();
        if d.iter().any(|&x| x > 32) {
            changed += 1;
        }
        diffs.extend(d);
    }
    let mean = diffs.iter().map(|&d| d as f64).sum::<f64>() / diffs.len() as f64;
    diffs.sort_unstable();
    let p99 = diffs[(diffs.len() as f64 * 0.99) as usize] as f64;
    Stats { mean, p99, changed }
}

fn diff_image(a: &Image, b: &Image) -> Image {
    let rgba = a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .flat_map(|(pa, pb)| {
            let d = |k: usize| (pa[k].abs_diff(pb[k]) as u32 * 8).min(255) as u8;
            [d(0), d(1), d(2), 255]
        })
        .collect();
    Image {
        width: a.width,
        height: a.height,
        rgba,
    }
}

#[test]
fn paper_frames_match_the_golden_images() {
    let Some(ctx) = common::gpu() else { return };
    let bless = std::env::var("BLESS").as_deref() == Ok("1");
    let sc = Scenario::paper();
    let mut failures = Vec::new();
    for t in [0.0, 5.0] {
        let world = stereoservo::sim::world_at(&sc, t).unwrap();
        let frame = render_frame(&ctx, &sc, &world).unwrap();
        let mut named: Vec<(String, &Image)> = Vec::new();
        for (i, f) in sc.followers().iter().enumerate() {
            named.push((format!("paper_t{t}_{}_left", f.id), &frame.views[2 * i]));
            named.push((format!("paper_t{t}_{}_right", f.id), &frame.views[2 * i + 1]));
        }
        named.push((format!("paper_t{t}_overview"), &frame.overview));
        for (name, image) in named {
            let path = golden_dir().join(format!("{name}.png"));
            if bless {
                write_png(&path, image).unwrap();
                continue;
            }
            if !path.exists() {
                failures.push(format!(
                    "{name}: no golden image at {} (BLESS=1 writes it)",
                    path.display()
                ));
                continue;
            }
            let golden = read_png(&path).unwrap();
            if (golden.width, golden.height) != (image.width, image.height) {
                failures.push(format!(
                    "{name}: size {}×{} vs golden {}×{}",
                    image.width, image.height, golden.width, golden.height
                ));
                continue;
            }
            let s = compare(image, &golden);
            println!("{name}: mean {:.4}, p99 {}, changed {}", s.mean, s.p99, s.changed);
            if s.mean > MEAN_MAX || s.p99 > P99_MAX || s.changed > CHANGED_MAX {
                let actual = golden_dir().join(format!("{name}-actual.png"));
                let diff = golden_dir().join(format!("{name}-diff.png"));
                write_png(&actual, image).unwrap();
                write_png(&diff, &diff_image(image, &golden)).unwrap();
                failures.push(format!(
                    "{name}: mean {:.4} (≤ {MEAN_MAX}), p99 {} (≤ {P99_MAX}), {} pixels changed by > 32 (≤ {CHANGED_MAX}); see {} and {}",
                    s.mean,
                    s.p99,
                    s.changed,
                    actual.display(),
                    diff.display()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "golden images differ:\n{}", failures.join("\n"));
}
