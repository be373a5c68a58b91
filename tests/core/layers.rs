//! The layering of docs/design.md §6, from the source text: each
//! top-level module of `src/` names (through `crate::…`) only the modules
//! below it, so the loop (`sim`) builds without the GPU stack and the
//! renderer knows nothing of the loop. The same reading as
//! `../shared/tools/layers.py src`.

use std::collections::BTreeSet;
use std::path::Path;

/// Each module and what it may name.
const LAYERS: &[(&str, &[&str])] = &[
    ("error", &[]),
    ("model", &[]),
    ("vision", &["model"]),
    ("control", &["model"]),
    ("estimate", &["model"]),
    ("scenario", &["error", "model", "vision", "estimate"]),
    ("world", &["error", "model", "vision", "scenario"]),
    (
        "sim",
        &["error", "model", "vision", "scenario", "world", "control", "estimate"],
    ),
    ("render", &["error", "model", "vision", "scenario", "world"]),
    (
        "rendered",
        &[
            "error", "model", "control", "estimate", "vision", "scenario", "world", "sim", "render",
        ],
    ),
    (
        "record",
        &[
            "error", "model", "control", "estimate", "vision", "scenario", "world", "sim", "render", "rendered",
        ],
    ),
    (
        "sweep",
        &[
            "error", "model", "control", "estimate", "vision", "scenario", "world", "sim", "render", "rendered",
            "record",
        ],
    ),
    (
        "job",
        &[
            "error", "model", "control", "estimate", "vision", "scenario", "world", "sim", "render", "rendered",
            "record",
        ],
    ),
    (
        "bench",
        &[
            "error", "model", "control", "estimate", "vision", "scenario", "world", "sim", "render", "rendered",
            "record",
        ],
    ),
];

/// Source text without `//` and `/* */` comments.
fn strip_comments(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find("/*") {
        out.push_str(&rest[..start]);
        rest = rest[start..].find("*/").map_or("", |end| &rest[start + end + 2..]);
    }
    out.push_str(rest);
    out.lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules a file names through `crate::x` or `crate::{x, y}`.
fn named(text: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut out = BTreeSet::new();
    let text = strip_comments(text);
    for (at, _) in text.match_indices("crate::") {
        let after = &text[at + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            out.extend(group.split(',').map(|part| ident(part.trim())));
        } else {
            out.insert(ident(after));
        }
    }
    out
}

fn rust_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        }
    }
    files
}

#[test]
fn every_module_names_only_the_layers_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut modules: Vec<String> = Vec::new();
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if name != "lib" && name != "main" && (path.is_dir() || path.extension().is_some_and(|e| e == "rs")) {
            modules.push(name);
        }
    }
    let top: BTreeSet<&str> = modules.iter().map(String::as_str).collect();
    let mut wrong = Vec::new();
    for module in &modules {
        // The command line is the binary's: it names the library as
        // `stereoservo::…`, never `crate::…` of it.
        if module == "cli" {
            continue;
        }
        let allowed = LAYERS
            .iter()
            .find(|(m, _)| m == module)
            .unwrap_or_else(|| panic!("module `{module}` has no place in the layers of docs/design.md §6"))
            .1;
        let path = src.join(module);
        let files = if path.is_dir() {
            rust_files(&path)
        } else {
            vec![src.join(format!("{module}.rs"))]
        };
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap();
            for name in named(&text) {
                if name != *module && top.contains(name.as_str()) && !allowed.contains(&name.as_str()) {
                    wrong.push(format!("{} names `{name}`", file.display()));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "layering broken:\n{}", wrong.join("\n"));
}

#[test]
fn the_reading_sees_grouped_and_inline_paths_and_skips_comments() {
    let text = "use crate::{model::x, vision};\nfn f() { crate::world::g(); }\n// crate::render\n/* crate::sim */";
    let found: Vec<String> = named(text).into_iter().collect();
    assert_eq!(found, ["model", "vision", "world"]);
}
