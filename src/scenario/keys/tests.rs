//! The reference held to the parser, the built-in scenarios and the
//! choices' spellings.

use std::cell::RefCell;
use std::collections::BTreeSet;

use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};

use super::*;
use crate::scenario::raw::RawScenario;
use crate::scenario::{BUILTIN_NAMES, Override, Scenario, builtin_source};

/// A deserializer that answers every request with a value of the type
/// asked for and records the field names of every struct on the way:
/// handed to `RawScenario::deserialize`, it lists every key the parser
/// accepts, however deep (the same `FIELDS` serde's derive refuses
/// unknown keys with).
struct Probe<'a> {
    path: String,
    found: &'a RefCell<BTreeSet<String>>,
}

impl<'a> Probe<'a> {
    fn at(&self, name: &str) -> Probe<'a> {
        let path = if self.path.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.path)
        };
        Probe {
            path,
            found: self.found,
        }
    }
}

/// toml's `Spanned` deserializes as a struct of these fields.
const SPANNED: &str = "$__serde_spanned_private_Spanned";

struct Fields<'a> {
    probe: Probe<'a>,
    fields: &'static [&'static str],
    next: usize,
}

impl<'de> MapAccess<'de> for Fields<'_> {
    type Error = de::value::Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Self::Error> {
        match self.fields.get(self.next) {
            Some(f) => seed.deserialize(de::value::BorrowedStrDeserializer::new(f)).map(Some),
            None => Ok(None),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Self::Error> {
        let field = self.fields[self.next];
        self.next += 1;
        seed.deserialize(self.probe.at(field))
    }
}

struct Elements<'a> {
    probe: &'a Probe<'a>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_> {
    type Error = de::value::Error;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, Self::Error> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(Probe {
            path: self.probe.path.clone(),
            found: self.probe.found,
        })
        .map(Some)
    }
}

impl<'de> de::Deserializer<'de> for Probe<'_> {
    type Error = de::value::Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        // Only the choices that take a bare `true` ask for "any".
        v.visit_str("true")
    }
    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_bool(true)
    }
    fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_u64(1)
    }
    fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_u32(1)
    }
    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_f64(1.0)
    }
    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_str("x")
    }
    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_str("x")
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_some(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_seq(Elements { probe: &self, left: 1 })
    }
    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, Self::Error> {
        v.visit_seq(Elements {
            probe: &self,
            left: len,
        })
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Self::Error> {
        if name == SPANNED {
            // The value inside a span is the key itself.
            return v.visit_map(Fields {
                probe: Probe {
                    path: format!("{}\u{0}", self.path),
                    found: self.found,
                },
                fields,
                next: 0,
            });
        }
        let mut found = self.found.borrow_mut();
        for f in fields {
            found.insert(self.at(f).path);
        }
        drop(found);
        v.visit_map(Fields {
            probe: self,
            fields,
            next: 0,
        })
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Self::Error> {
        v.visit_enum(variants[0].into_deserializer())
    }

    serde::forward_to_deserialize_any! {
        i8 i16 i32 i64 i128 u8 u16 u128 f32 char bytes byte_buf unit unit_struct
        newtype_struct tuple_struct map identifier ignored_any
    }
}

/// The dotted keys the parser accepts, entries of arrays of tables as
/// `leader.*.omega`; the ones that are tables themselves left out.
fn parser_keys() -> BTreeSet<String> {
    let found = RefCell::new(BTreeSet::new());
    <RawScenario as serde::Deserialize>::deserialize(Probe {
        path: String::new(),
        found: &found,
    })
    .expect("the probe answers every request");
    let all = found.into_inner();
    // A table is a key that others lie under.
    let is_table = |k: &str| {
        all.iter()
            .any(|o| o.len() > k.len() && o.starts_with(k) && o.as_bytes()[k.len()] == b'.')
    };
    all.iter()
        .filter(|k| !k.contains('\u{0}') && !is_table(k))
        .map(|k| {
            let mut parts: Vec<&str> = k.split('.').collect();
            if matches!(parts[0], "leader" | "follower" | "edge") {
                parts.insert(1, "*");
            }
            parts.join(".")
        })
        .collect()
}

fn documented() -> BTreeSet<String> {
    all_keys().into_iter().map(|k| k.key).collect()
}

#[test]
fn every_key_the_parser_accepts_is_documented_and_every_documented_key_exists() {
    let parser = parser_keys();
    let docs = documented();
    let undocumented: Vec<_> = parser.difference(&docs).collect();
    let unknown: Vec<_> = docs.difference(&parser).collect();
    assert!(
        undocumented.is_empty(),
        "keys without a doc in src/scenario/keys/reference.rs: {undocumented:?}"
    );
    assert!(
        unknown.is_empty(),
        "documented keys the parser does not know: {unknown:?}"
    );
    assert!(parser.len() > 90, "the probe found only {} keys", parser.len());
}

#[test]
fn every_documented_key_is_taken_by_set() {
    let paper = Scenario::paper();
    for k in all_keys() {
        let key = k.key.replace('*', "1");
        let value = match &k.default {
            DefaultValue::Literal(l) => l.clone(),
            DefaultValue::Words(_) => match k.ty {
                "float" => "0.5".into(),
                "string" => "\"x\"".into(),
                "[float; 5]" => "[0.0, 0.0, 0.0, 0.0, 0.0]".into(),
                _ => "[0.0, 0.0]".into(),
            },
        };
        if let Err(e) = paper.with_overrides(&[Override::set(&key, value.parse::<toml_edit::Value>().unwrap())]) {
            let message = e.to_string();
            assert!(!message.contains("unknown field"), "--set {key}={value}: {message}");
        }
    }
}

#[test]
fn every_key_of_the_built_in_scenarios_is_documented() {
    let docs = documented();
    for name in BUILTIN_NAMES {
        let doc: toml_edit::DocumentMut = builtin_source(name).unwrap().parse().unwrap();
        let mut keys = Vec::new();
        for (table, item) in doc.iter() {
            match item {
                toml_edit::Item::Table(t) => keys.extend(t.iter().map(|(k, _)| format!("{table}.{k}"))),
                toml_edit::Item::ArrayOfTables(a) => {
                    for t in a.iter() {
                        keys.extend(t.iter().map(|(k, _)| format!("{table}.*.{k}")));
                    }
                }
                _ => keys.push(table.to_string()),
            }
        }
        assert!(keys.len() > 20, "{name}: {keys:?}");
        for k in keys {
            assert!(docs.contains(&k), "{name}.toml's `{k}` is not in the reference");
        }
    }
}

/// The backquoted names after "expected" in serde's message for an
/// unknown variant.
fn expected_names(message: &str) -> Vec<String> {
    let tail = message
        .split("expected")
        .nth(1)
        .unwrap_or_else(|| panic!("no choices in {message:?}"));
    tail.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

#[test]
fn the_choices_are_spelt_as_the_parser_spells_them() {
    let paper = Scenario::paper();
    let mut checked = 0;
    for k in all_keys() {
        let Some(choices) = k.range.split_once('"').map(|(head, _)| head) else {
            continue;
        };
        let list = &k.range[choices.len()..];
        let documented: Vec<String> = list.split('"').skip(1).step_by(2).map(str::to_string).collect();
        let key = k.key.replace('*', "1");
        let value = if k.ty.starts_with("list") {
            "[\"nope\"]"
        } else {
            "\"nope\""
        };
        let err = paper
            .with_overrides(&[Override::set(&key, value.parse::<toml_edit::Value>().unwrap())])
            .expect_err(&key)
            .to_string();
        let mut expected = expected_names(&err);
        let mut documented_sorted = documented.clone();
        expected.sort();
        documented_sorted.sort();
        assert_eq!(documented_sorted, expected, "{key}: {err}");
        checked += 1;
    }
    assert!(checked >= 12, "{checked}");
}
