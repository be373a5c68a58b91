//! One belief (issue 31): a follower computes with what it believes of its
//! cameras and arm (`Scenario::belief`, `rig_calibration`'s believed half,
//! its encoders' readings), never with the truth. The truth is read only to make the images and the plant's
//! motion, to score and record a run, to validate, and where a key asks
//! for it (`controller.desired` / `feedback` = "true"). This test lists
//! every place in `src/` (outside the scenario module that defines the
//! accessors, and outside test modules) that reads the truth — the
//! scenario's `intrinsics()`, `lens()`, `arm()`, `mount()`, `stereo()` and
//! the world's true camera poses `world.cameras` — with why it may, and
//! fails on any read it does not list.

use std::collections::BTreeMap;
use std::path::Path;

/// What reads the truth.
const TRUTH: &[&str] = &[
    ".intrinsics()",
    ".lens()",
    ".arm()",
    ".mount()",
    ".stereo()",
    "world.cameras",
];

/// A file allowed to read the truth, how often each accessor, and why.
struct Allowed(&'static str, &'static [(&'static str, usize)], &'static str);

/// Every read found: per file, per accessor, the lines (number, text).
type Reads = BTreeMap<String, BTreeMap<&'static str, Vec<(usize, String)>>>;

/// Every file allowed to read the truth.
const ALLOWED: &[Allowed] = &[
    Allowed("src/bench.rs", &[(".intrinsics()", 1)], "renders: the image size"),
    Allowed(
        "src/cli/check.rs",
        &[(".stereo()", 2), (".intrinsics()", 1), (".arm()", 1), (".mount()", 1)],
        "reports the scenario as written (desired features, start in view)",
    ),
    Allowed("src/cli/render.rs", &[(".intrinsics()", 1)], "renders: the image size"),
    Allowed(
        "src/record/features.rs",
        &[(".intrinsics()", 3), (".mount()", 1), ("world.cameras", 1)],
        "records the ground truth (features.json)",
    ),
    Allowed(
        "src/record/mcap.rs",
        &[
            (".stereo()", 1),
            ("world.cameras", 2),
            (".intrinsics()", 2),
            (".mount()", 2),
            (".lens()", 1),
            (".arm()", 3),
        ],
        "records the truth: calibration messages, the true scene, true features beside measured",
    ),
    Allowed(
        "src/render/mod.rs",
        &[
            (".mount()", 1),
            (".intrinsics()", 2),
            ("world.cameras", 2),
            (".lens()", 1),
            (".arm()", 1),
        ],
        "renders the true scene through the true cameras",
    ),
    Allowed("src/render/scene.rs", &[(".arm()", 1)], "renders the true arms"),
    Allowed(
        "src/rendered/matching.rs",
        &[(".intrinsics()", 1), (".mount()", 1), ("world.cameras", 1)],
        "scores: the ground-truth cause of every loss",
    ),
    Allowed(
        "src/rendered/mod.rs",
        &[(".intrinsics()", 1)],
        "renders: the image size",
    ),
    Allowed(
        "src/rendered/pipeline.rs",
        &[(".intrinsics()", 2)],
        "renders: the image size",
    ),
    Allowed(
        "src/rendered/roi.rs",
        &[
            (".intrinsics()", 7),
            (".lens()", 4),
            (".mount()", 1),
            ("world.cameras", 1),
            (".arm()", 2),
        ],
        "renders: which windows to draw, checked against the true scene (never a measurement)",
    ),
    Allowed(
        "src/sim/analytic.rs",
        &[
            (".stereo()", 1),
            (".mount()", 1),
            (".intrinsics()", 1),
            ("world.cameras", 2),
        ],
        "makes the image: the analytic measurement projects the truth",
    ),
    Allowed(
        "src/sim/bookkeeping.rs",
        &[(".arm()", 2)],
        "scores: true tips for the metrics",
    ),
    Allowed(
        "src/sim/camera.rs",
        &[(".arm()", 2)],
        "the world: leaders' arms by inverse kinematics, followers' true speeds for the renderer's windows",
    ),
    Allowed(
        "src/sim/follower.rs",
        &[(".arm()", 2)],
        "scores: the true containment error",
    ),
    Allowed(
        "src/sim/mod.rs",
        &[(".arm()", 1)],
        "the world: the leaders' arms at the start",
    ),
    Allowed(
        "src/sim/tracker.rs",
        &[(".stereo()", 1)],
        "asked for: `controller.feedback = \"true\"` images the true target point",
    ),
    Allowed(
        "src/world.rs",
        &[(".arm()", 2), (".mount()", 3), (".stereo()", 2), (".intrinsics()", 1)],
        "the world itself, and what `controller.desired = \"true\"` and the true image error score with",
    ),
];

/// Every truth read in the non-test code of `src/` outside `src/scenario/`:
/// per file, per accessor, the lines.
fn truth_reads(root: &Path) -> Reads {
    let mut out = Reads::new();
    let mut stack = vec![root.join("src")];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                if !path.ends_with("scenario") {
                    stack.push(path);
                }
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let name = path.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
            let text = std::fs::read_to_string(&path).unwrap();
            for (n, line) in text.lines().enumerate() {
                if line.trim_start().starts_with("#[cfg(test)]") {
                    break;
                }
                let code = line.split("//").next().unwrap();
                for pat in TRUTH {
                    for _ in 0..code.matches(pat).count() {
                        out.entry(name.clone())
                            .or_default()
                            .entry(pat)
                            .or_default()
                            .push((n + 1, line.trim().to_string()));
                    }
                }
            }
        }
    }
    out
}

#[test]
fn the_truth_is_read_only_to_render_score_record_validate_or_where_asked() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let found = truth_reads(root);
    let mut problems = Vec::new();
    for (file, reads) in &found {
        let allowed = ALLOWED.iter().find(|a| a.0 == file);
        for (pat, lines) in reads {
            let limit = allowed
                .and_then(|a| a.1.iter().find(|(p, _)| p == pat))
                .map_or(0, |(_, n)| *n);
            if lines.len() != limit {
                let at: Vec<String> = lines.iter().map(|(n, l)| format!("  {file}:{n}: {l}")).collect();
                problems.push(format!(
                    "{file} reads the truth `{pat}` {} times, {limit} listed{}:\n{}",
                    lines.len(),
                    allowed.map_or(String::new(), |a| format!(" ({})", a.2)),
                    at.join("\n")
                ));
            }
        }
    }
    for Allowed(file, counts, why) in ALLOWED {
        for (pat, n) in counts.iter() {
            let seen = found.get(*file).and_then(|r| r.get(pat)).map_or(0, Vec::len);
            if seen == 0 {
                problems.push(format!(
                    "{file} is listed as reading `{pat}` {n} times ({why}) but reads it none"
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "a follower computes with what it believes (Scenario::belief, its encoders); the truth only renders, \
         scores, records, validates, or \
         answers a key that asks for it. Use the belief, or list the read here with its reason:\n{}",
        problems.join("\n")
    );
}
