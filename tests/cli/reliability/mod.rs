//! Reliability (issue 6): hostile scenarios, numerical and GPU faults,
//! lost sight, the safety of the output directory, and long runs. Every
//! case states what it gets: refused at validation (exit 2, naming the key
//! or robot), run with the problem logged, or stopped with every output
//! finished (exit 1).

mod faults;
mod input;
mod long_runs;
mod output_safety;
mod sight;

use std::path::Path;
use std::process::Output;

use stereoservo::Scenario;

use crate::common::{self, PAPER, replaced};

/// `run --measure analytic --duration T --out DIR`, then `extra`.
fn analytic_run(out: &Path, duration: &str, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args = vec![
        "run",
        "--measure",
        "analytic",
        "--duration",
        duration,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    common::stereoservo_with_env(&args, env)
}

/// A scenario with one leader and `n` followers in a chain, tips on a grid
/// 3 cm apart (each derives its own base).
fn many_followers(n: usize) -> String {
    let mut s = String::from(
        "name = \"many\"\nduration = 0.2\n[[leader]]\nid = \"L1\"\nbase = [1.26, 0.38]\ntip0 = [0.66, 0.38]\n",
    );
    for i in 0..n {
        let (x, y) = (0.36 - 0.03 * (i % 40) as f64, 0.23 - 0.03 * (i / 40) as f64);
        s += &format!("[[follower]]\nid = \"F{i}\"\ntip0 = [{x:.3}, {y:.3}]\nq0_deg = [240.0, -150.0]\n");
    }
    s += "[[edge]]\nfrom = \"L1\"\nto = \"F0\"\n";
    for i in 1..n {
        s += &format!("[[edge]]\nfrom = \"F{}\"\nto = \"F{i}\"\n", i - 1);
    }
    s
}

/// The paper with a narrower image (rows are the lateral direction) and
/// L1 swinging 15 cm up and down: neighbours leave the field of view.
fn narrow_view(height: u32) -> Scenario {
    let text = replaced(
        &replaced(
            PAPER,
            "amplitude = [0.03, 0.04]\nomega = [0.30, 0.15]",
            "amplitude = [0.0, 0.15]\nomega = [0.0, 1.0]",
        ),
        "height = 640",
        &format!("height = {height}"),
    );
    let sc = Scenario::from_toml(&text, "narrow.toml").unwrap();
    // The losses these tests need were found with the paper's diagonal
    // network, whose lag lets L2 leave F2's view; the grid tracks the
    // swinging leaders closely enough to keep it in.
    common::with(
        &sc,
        &[
            ("duration", "10.0"),
            ("controller.rbf_centres", "\"diagonal\""),
            ("controller.rbf_nodes", "7"),
        ],
    )
}
