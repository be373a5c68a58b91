//! Changes to a scenario's source by dotted key (`--set KEY=VALUE`, the
//! shorthand flags, sweep levels), applied to the TOML text itself so that
//! the result goes through exactly the validation a file does. The edit
//! keeps the rest of the document as it was, comments included.

use toml_edit::{DocumentMut, Item, TableLike, Value};

use crate::error::{Error, Result};

/// One change to a scenario: a dotted key and a TOML value.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key: `noise.latency_frames`, `camera.width`; an entry of
    /// `[[leader]]`, `[[follower]]` or `[[edge]]` by its id or its 1-based
    /// position: `leader.L2.omega`, `edge.3.weight`.
    pub key: String,
    /// The value as a TOML literal (`2`, `0.5`, `"gpu"`, `[0.3, 0.15]`); a
    /// bare word is taken as a string (`gpu`).
    pub value: String,
    /// How it was asked for, for messages: `--set noise.latency_frames=2`,
    /// `--duration 2`.
    pub origin: String,
}

impl Override {
    /// `KEY=VALUE`, as `--set` takes it.
    pub fn parse_set(arg: &str) -> Result<Override> {
        let origin = format!("--set {arg}");
        let Some((key, value)) = arg.split_once('=') else {
            return Err(invalid(
                &origin,
                "expected KEY=VALUE, e.g. noise.latency_frames=2".into(),
            ));
        };
        let (key, value) = (key.trim(), value.trim());
        check_key(key).map_err(|m| invalid(&origin, m))?;
        Ok(Override {
            key: key.into(),
            value: value.into(),
            origin,
        })
    }

    /// `key = value`, set from code (a sweep's level, a benchmark's
    /// setting), named in messages as `--set` would be.
    pub fn set(key: &str, value: impl Into<Value>) -> Override {
        let value = value.into().to_string();
        Override {
            origin: format!("--set {key}={value}"),
            key: key.into(),
            value,
        }
    }

    /// A shorthand flag for one key: `--duration 2` is `duration = 2.0`.
    pub fn flag(flag: &str, key: &str, value: impl Into<Value>) -> Override {
        let value = value.into().to_string();
        Override {
            origin: format!("{flag} {value} (--set {key}={value})"),
            key: key.into(),
            value,
        }
    }
}

/// An override's value as a table cell shows it: a string without its
/// quotes, anything else as written.
pub fn plain_value(text: &str) -> String {
    match text.trim().parse::<Value>() {
        Ok(Value::String(s)) => s.value().clone(),
        _ => text.trim().to_string(),
    }
}

fn invalid(origin: &str, message: String) -> Error {
    Error::ScenarioInvalid {
        file: origin.into(),
        line: None,
        message,
    }
}

fn check_key(key: &str) -> Result<(), String> {
    let bare = |part: &str| !part.is_empty() && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if key.split('.').all(bare) {
        Ok(())
    } else {
        Err(format!(
            "`{key}` is not a dotted key of bare names (letters, digits, `_`, `-`), e.g. noise.latency_frames"
        ))
    }
}

/// The value of an override as TOML: a literal, or a bare word as a string.
fn parse_value(text: &str) -> Result<Value, String> {
    match text.parse::<Value>() {
        Ok(v) => Ok(v.decorated(" ", "")),
        Err(e) => {
            let word = !text.is_empty() && text.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if word {
                Ok(Value::from(text).decorated(" ", ""))
            } else {
                Err(format!(
                    "`{text}` is not a TOML value ({}); strings are quoted, arrays bracketed: \"gpu\", [0.3, 0.15]",
                    e.to_string().trim()
                ))
            }
        }
    }
}

/// Whether `source` is a TOML document by the spec (its integers fit in 64
/// signed bits), with the parser's message if not.
pub(super) fn check_document(source: &str) -> Result<(), String> {
    source.parse::<DocumentMut>().map(drop).map_err(|e| e.to_string())
}

/// `source` with every override applied in order.
pub(super) fn apply(source: &str, overrides: &[Override]) -> Result<String> {
    let mut doc: DocumentMut = source
        .parse()
        .map_err(|e: toml_edit::TomlError| invalid("the scenario", e.to_string()))?;
    for o in overrides {
        check_key(&o.key).map_err(|m| invalid(&o.origin, m))?;
        let value = parse_value(&o.value).map_err(|m| invalid(&o.origin, m))?;
        let parts: Vec<&str> = o.key.split('.').collect();
        set(doc.as_table_mut(), false, &parts, "", value).map_err(|m| invalid(&o.origin, m))?;
    }
    Ok(doc.to_string())
}

/// Sets `parts` (a dotted key below `prefix`) in `table` (an inline table
/// if `inline`) to `value`, creating missing tables, keeping the comment
/// of a value it replaces.
fn set(table: &mut dyn TableLike, inline: bool, parts: &[&str], prefix: &str, value: Value) -> Result<(), String> {
    let (first, rest) = parts.split_first().expect("a key has at least one part");
    let path = if prefix.is_empty() {
        first.to_string()
    } else {
        format!("{prefix}.{first}")
    };
    if rest.is_empty() {
        return match table.get_mut(first) {
            Some(Item::Value(old)) => {
                let mut value = value;
                *value.decor_mut() = old.decor().clone();
                *old = value;
                Ok(())
            }
            Some(Item::None) | None => {
                table.insert(first, Item::Value(value));
                Ok(())
            }
            Some(_) => Err(format!("`{path}` is a table, not a value: set one of its keys")),
        };
    }
    // An inline table holds only values: what is missing inside one is
    // made inline too.
    let item = table.entry(first).or_insert_with(|| {
        if inline {
            Item::Value(Value::InlineTable(Default::default()))
        } else {
            let mut t = toml_edit::Table::new();
            t.set_implicit(true);
            Item::Table(t)
        }
    });
    if let Some(entries) = item.as_array_of_tables_mut() {
        let (selector, rest) = rest.split_first().expect("checked above");
        if rest.is_empty() {
            return Err(format!(
                "`{path}.{selector}` names an entry of [[{path}]], not a value: add its key, e.g. {path}.{selector}.weight"
            ));
        }
        let ids: Vec<String> = entries
            .iter()
            .map(|t| t.get("id").and_then(|v| v.as_str()).unwrap_or("").to_string())
            .collect();
        let index = match ids.iter().position(|id| id == selector) {
            Some(k) => k,
            None => match selector.parse::<usize>() {
                Ok(k) if (1..=entries.len()).contains(&k) => k - 1,
                _ => {
                    return Err(format!(
                        "no [[{path}]] entry `{selector}`: give an id ({}) or a position 1..={}",
                        ids.iter()
                            .filter(|id| !id.is_empty())
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", "),
                        entries.len()
                    ));
                }
            },
        };
        let entry = entries.get_mut(index).expect("index in range");
        return set(entry, false, rest, &format!("{path}.{selector}"), value);
    }
    let inline = item.is_inline_table();
    match item.as_table_like_mut() {
        Some(t) => set(t, inline, rest, &path, value),
        None => Err(format!("`{path}` is a value, not a table")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set_one(source: &str, arg: &str) -> Result<String> {
        apply(source, &[Override::parse_set(arg)?])
    }

    #[test]
    fn a_set_replaces_the_value_and_keeps_its_comment_and_every_other_line() {
        let src = "name = \"x\"\n\n[noise]\nlatency_frames = 0   # frames\ndrop_prob = 0.0\n";
        let out = set_one(src, "noise.latency_frames=2").unwrap();
        assert_eq!(
            out,
            "name = \"x\"\n\n[noise]\nlatency_frames = 2   # frames\ndrop_prob = 0.0\n"
        );
    }

    #[test]
    fn missing_tables_and_keys_are_created() {
        let out = set_one("name = \"x\"\n", "render.extract=gpu").unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(doc["render"]["extract"].as_str(), Some("gpu"));
    }

    #[test]
    fn array_entries_are_chosen_by_id_or_position() {
        let src = "[[leader]]\nid = \"L1\"\nomega = [0.3, 0.15]\n\n[[leader]]\nid = \"L2\"\n\n[[edge]]\nfrom = \"L1\"\nto = \"F1\"\n";
        let out = apply(
            src,
            &[
                Override::parse_set("leader.L2.omega=[0.1, 0.2]").unwrap(),
                Override::parse_set("edge.1.weight=2.5").unwrap(),
            ],
        )
        .unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(doc["leader"][1]["omega"].as_array().unwrap().len(), 2);
        assert_eq!(doc["edge"][0]["weight"].as_float(), Some(2.5));
        let err = set_one(src, "leader.L9.omega=[0, 0]").unwrap_err().to_string();
        assert!(
            err.contains("no [[leader]] entry `L9`") && err.contains("L1, L2"),
            "{err}"
        );
    }

    #[test]
    fn malformed_keys_and_values_are_refused_naming_the_argument() {
        for (arg, needle) in [
            ("noise.latency_frames", "expected KEY=VALUE"),
            ("noise..x=1", "not a dotted key"),
            ("noise.x=[1, 2", "not a TOML value"),
            ("noise=1.0", ""),
        ] {
            let result = set_one("[noise]\nx = 0\n", arg);
            if needle.is_empty() {
                // Replacing a table by a value is the schema's business:
                // validation refuses it with the file's own message.
                continue;
            }
            let err = result.unwrap_err().to_string();
            assert!(err.contains(&format!("--set {arg}")), "{err}");
            assert!(err.contains(needle), "{err}");
        }
        let err = set_one("[noise]\nx = 0\n", "noise.x.y=1").unwrap_err().to_string();
        assert!(err.contains("`noise.x` is a value, not a table"), "{err}");
    }

    #[test]
    fn shorthand_flags_name_the_flag_and_the_key() {
        let o = Override::flag("--duration", "duration", 2.5);
        assert_eq!(o.value, "2.5");
        assert_eq!(o.origin, "--duration 2.5 (--set duration=2.5)");
        assert_eq!(
            Override::flag("--noise-px", "noise.centroid_sigma_px", f64::NAN).value,
            "nan"
        );
    }
}
