//! A property test over the scenario parser and validator (issue 6): any
//! byte string is either a valid scenario or an error with exit code 2
//! that names the file — never a panic, a hang, or a NaN inside a
//! "valid" scenario; and a valid scenario runs its first control steps
//! without a panic (a non-finite state there is the clear runtime error,
//! exit 1, not a silent NaN).
//!
//! The inputs are structured mutations of `paper.toml` (numbers replaced
//! by hostile values, lines deleted, duplicated, swapped, truncated,
//! spliced, bytes flipped) plus raw random bytes, from a fixed seed, so a
//! finding reproduces. Each finding is written to
//! `target/fuzz-findings/` for a regression test.
//!
//! In the suite: 20 000 executions. The long campaign:
//! `FUZZ_ITERS=200000 cargo test --release --test core -- --ignored long_fuzz_campaign`.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereoservo::scenario::Override;
use stereoservo::sim::{self, Analytic, Discard};
use stereoservo::{Error, Scenario};

use crate::common::PAPER;

/// Numbers a careless or hostile file might hold.
const HOSTILE: &[&str] = &[
    "0",
    "-0.0",
    "-1",
    "1",
    "0.5",
    "1e-300",
    "1e300",
    "-1e300",
    "1.7976931348623157e308",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551615",
    "-9223372036854775808",
    "100000",
    "1e9",
    "3.0e-9",
    "\"text\"",
    "[]",
    "[1.0]",
    "[1.0, 2.0, 3.0]",
    "true",
    "{}",
];

fn mutate(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let lines: Vec<&str> = PAPER.lines().collect();
    match rng.random_range(0..9) {
        // Raw bytes.
        0 => (0..rng.random_range(0..300)).map(|_| rng.random()).collect(),
        // Replace the values of one to three keys with hostile ones.
        1..=3 => {
            let keyed: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains('=')).collect();
            let mut ls: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            for _ in 0..rng.random_range(1..=3) {
                let i = keyed[rng.random_range(0..keyed.len())];
                let key = ls[i].split_once('=').map(|(k, _)| k.to_string()).unwrap_or_default();
                ls[i] = format!("{key}= {}", HOSTILE[rng.random_range(0..HOSTILE.len())]);
            }
            ls.join("\n").into_bytes()
        }
        // Delete, duplicate or swap lines.
        4 => {
            let mut ls: Vec<&str> = lines.clone();
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..ls.len());
                match rng.random_range(0..3) {
                    0 => {
                        ls.remove(i);
                    }
                    1 => ls.insert(i, ls[i]),
                    _ => {
                        let j = rng.random_range(0..ls.len());
                        ls.swap(i, j);
                    }
                }
                if ls.is_empty() {
                    break;
                }
            }
            ls.join("\n").into_bytes()
        }
        // Truncate anywhere (inside a string, a table header, a number).
        5 => PAPER.as_bytes()[..rng.random_range(0..PAPER.len())].to_vec(),
        // Flip bytes.
        6 => {
            let mut b = PAPER.as_bytes().to_vec();
            for _ in 0..rng.random_range(1..10) {
                let i = rng.random_range(0..b.len());
                b[i] = rng.random();
            }
            b
        }
        // Splice two pieces of the file.
        7 => {
            let b = PAPER.as_bytes();
            let (x, y) = (rng.random_range(0..b.len()), rng.random_range(0..b.len()));
            [&b[..x.min(y)], &b[x.max(y)..], &b[x.min(y)..x.max(y)]].concat()
        }
        // Many robots or edges appended.
        _ => {
            let mut s = PAPER.to_string();
            for k in 0..rng.random_range(1..40) {
                let y = 0.2 + 0.02 * k as f64;
                if rng.random_bool(0.5) {
                    s.push_str(&format!(
                        "\n[[leader]]\nid = \"Y{k}\"\nbase = [1.2, {y}]\ntip0 = [0.6, {y}]\nelbow = \"up\"\n"
                    ));
                } else {
                    s.push_str(&format!(
                        "\n[[follower]]\nid = \"X{k}\"\ntip0 = [{}, {y}]\nq0_deg = [240.0, -150.0]\n",
                        0.1 - 0.02 * k as f64
                    ));
                    s.push_str(&format!("\n[[edge]]\nfrom = \"L1\"\nto = \"X{k}\"\n"));
                }
            }
            s.into_bytes()
        }
    }
}

/// Whether `Debug` text holds a non-finite number.
fn has_non_finite(debug: &str) -> bool {
    debug
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == '.'))
        .any(|tok| matches!(tok, "NaN" | "inf" | "-inf"))
}

/// What one input did wrong, if anything.
fn check_one(bytes: &[u8]) -> Option<String> {
    // The bytes as `Scenario::load` hands a file's content over.
    let started = Instant::now();
    let parsed = catch_unwind(AssertUnwindSafe(|| Scenario::from_bytes(bytes, "fuzz.toml")));
    let elapsed = started.elapsed();
    if elapsed > Duration::from_secs(2) {
        return Some(format!("validation took {elapsed:?}"));
    }
    let scenario = match parsed {
        Err(_) => return Some("the parser or validator panicked".into()),
        Ok(Err(e)) => {
            let message = e.to_string();
            return if e.exit_code() != 2 {
                Some(format!("exit code {} for bad input: {message}", e.exit_code()))
            } else if !message.starts_with("fuzz.toml") {
                Some(format!("the error does not name the file: {message}"))
            } else {
                None
            };
        }
        Ok(Ok(sc)) => sc,
    };
    if has_non_finite(&format!("{scenario:?}")) {
        return Some("a valid scenario holds a non-finite number".into());
    }
    // Its first 20 control steps (or all of them, if fewer).
    let short = (20.0 * scenario.dt()).min(scenario.duration());
    let sc = match scenario.with_overrides(&[Override::flag("--duration", "duration", short)]) {
        Ok(sc) => sc,
        Err(e) => return Some(format!("a valid scenario refused 20 of its steps as duration: {e}")),
    };
    let run = catch_unwind(AssertUnwindSafe(|| {
        sim::run(&sc, &mut Analytic::new(sc.seed()), &mut Discard)
    }));
    match run {
        Err(_) => Some("the simulation of a valid scenario panicked".into()),
        Ok(Err(Error::NonFinite { .. })) | Ok(Ok(_)) => None,
        // A built-in law that gave a non-finite command (γ = 1e-300 makes
        // 1/(2γ²) infinite) is the same clear stop; one that panicked is a
        // bug.
        Ok(Err(Error::LawFailed { what, .. })) if !what.starts_with("the law panicked") => None,
        Ok(Err(e)) => Some(format!("a valid scenario failed to run: {e}")),
    }
}

fn campaign(iterations: usize, seed: u64) {
    // Panics are expected to be caught; keep their default report quiet
    // and count them instead.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut valid, mut findings) = (0usize, Vec::new());
    let started = Instant::now();
    for k in 0..iterations {
        let input = mutate(&mut rng);
        if let Some(problem) = check_one(&input) {
            findings.push((k, problem, input));
        } else if Scenario::from_bytes(&input, "fuzz.toml").is_ok() {
            valid += 1;
        }
    }
    std::panic::set_hook(hook);
    eprintln!(
        "{iterations} executions in {:.1} s: {valid} valid scenarios, {} findings",
        started.elapsed().as_secs_f64(),
        findings.len()
    );
    if !findings.is_empty() {
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-findings");
        std::fs::create_dir_all(&dir).unwrap();
        for (k, _, input) in &findings {
            std::fs::write(dir.join(format!("finding_{seed}_{k}.toml")), input).unwrap();
        }
        let first: Vec<String> = findings.iter().take(5).map(|(k, p, _)| format!("#{k}: {p}")).collect();
        panic!(
            "{} findings (inputs in {}):\n{}",
            findings.len(),
            dir.display(),
            first.join("\n")
        );
    }
    // The mutations must reach validation, not only the TOML parser.
    assert!(
        valid > iterations / 50,
        "only {valid} of {iterations} inputs were valid"
    );
}

#[test]
fn any_input_is_a_valid_scenario_or_an_exit_2_error_never_a_panic_hang_or_nan() {
    campaign(20_000, 1);
}

#[test]
#[ignore = "long campaign: FUZZ_ITERS=200000 cargo test --release --test core -- --ignored long_fuzz_campaign"]
fn long_fuzz_campaign() {
    let iterations = std::env::var("FUZZ_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    campaign(iterations, 2);
}

#[test]
fn hostile_numbers_in_every_key_are_refused_or_harmless() {
    // Exhaustively: each hostile value in each key of paper.toml, alone.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let lines: Vec<&str> = PAPER.lines().collect();
    let mut findings = Vec::new();
    let mut cases = 0;
    for (i, line) in lines.iter().enumerate() {
        let Some((key, _)) = line.split_once('=') else { continue };
        if key.trim_start().starts_with('#') {
            continue;
        }
        for value in HOSTILE {
            let mut ls = lines.clone();
            let replaced = format!("{key}= {value}");
            ls[i] = &replaced;
            let input = ls.join("\n");
            cases += 1;
            if let Some(problem) = check_one(input.as_bytes()) {
                findings.push(format!("line {} `{}` = {value}: {problem}", i + 1, key.trim()));
            }
        }
    }
    std::panic::set_hook(hook);
    eprintln!("{cases} single-key cases");
    assert!(findings.is_empty(), "{}", findings.join("\n"));
}
