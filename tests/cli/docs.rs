//! The reference in docs/ against what the program does: the scenario keys
//! are the output of `stereoservo keys --markdown`, and every field of a
//! real summary.json is documented in docs/outputs.md.

use std::collections::BTreeSet;
use std::path::Path;

use crate::common::{self, stderr, stereoservo};

fn docs(file: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs").join(file);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn docs_scenario_md_is_what_keys_markdown_prints() {
    let o = stereoservo(&["keys", "--markdown"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed = String::from_utf8(o.stdout).unwrap();
    assert!(
        printed == docs("scenario.md"),
        "docs/scenario.md differs from `stereoservo keys --markdown`: \
         regenerate it with `cargo run --release -- keys --markdown > docs/scenario.md`"
    );
    let plain = stereoservo(&["keys"]);
    assert!(plain.status.success(), "{}", stderr(&plain));
    let plain = String::from_utf8(plain.stdout).unwrap();
    for key in [
        "controller.law",
        "noise.centroid_sigma_px",
        "leader.*.omega",
        "metrics.window",
    ] {
        assert!(plain.contains(&format!("{key} (")), "`keys` lacks {key}");
        assert!(
            printed.contains(&format!("| `{key}` |")),
            "`keys --markdown` lacks {key}"
        );
    }
}

/// Every object key of a JSON value, at any depth.
fn field_names(v: &serde_json::Value, out: &mut BTreeSet<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                field_names(x, out);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| field_names(x, out)),
        _ => {}
    }
}

#[test]
fn every_field_of_a_real_summary_is_documented_in_docs_outputs_md() {
    let outputs = docs("outputs.md");
    let documented: BTreeSet<&str> = outputs.split('`').skip(1).step_by(2).collect();
    let dir = tempfile::tempdir().unwrap();
    let mut runs: Vec<(&str, Vec<&str>)> = vec![(
        "analytic",
        vec!["--measure", "analytic", "--set", "controller.estimator=kalman"],
    )];
    if common::gpu().is_some() {
        runs.push(("rendered", vec!["--set", "controller.estimator=kalman"]));
        runs.push(("lens", vec!["--scenario", "wide_lens"]));
    }
    for (name, args) in runs {
        let out = dir.path().join(name);
        let mut all = vec!["run", "--duration", "1", "--quiet", "--out", out.to_str().unwrap()];
        all.extend(args);
        let o = stereoservo(&all);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let mut fields = BTreeSet::new();
        field_names(&summary, &mut fields);
        let missing: Vec<&String> = fields.iter().filter(|f| !documented.contains(f.as_str())).collect();
        assert!(
            missing.is_empty(),
            "{name}: summary.json fields not in docs/outputs.md: {missing:?}"
        );
    }
}
