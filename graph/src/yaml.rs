//! A YAML document as a tree whose every node and key remembers its line:column.
//!
//! Parsed with serde-saphyr (panic-free, with spans). Everything later — overrides,
//! variables, the graph schema and operator params — works on this tree, so every
//! error can point back at the YAML node that caused it.

use std::fmt;

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_saphyr::Spanned;

use crate::diag::{Diagnostic, Loc, Origin};

/// One YAML value with its location.
#[derive(Clone, Debug, PartialEq)]
pub struct YamlNode {
    /// The value.
    pub value: Yaml,
    /// Where the value starts.
    pub loc: Loc,
}

/// A mapping key with its location.
#[derive(Clone, Debug, PartialEq)]
pub struct YamlKey {
    /// The key text.
    pub name: String,
    /// Where the key starts.
    pub loc: Loc,
}

/// The YAML data model (mapping order and duplicate keys are preserved).
#[derive(Clone, Debug, PartialEq)]
pub enum Yaml {
    /// `~`, `null` or nothing.
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// An integer that fits in `i64`.
    Int(i64),
    /// A floating-point number.
    Float(f64),
    /// A string scalar.
    Str(String),
    /// A sequence.
    Seq(Vec<YamlNode>),
    /// A mapping, in document order, duplicates kept (validation reports them).
    Map(Vec<(YamlKey, YamlNode)>),
}

impl Yaml {
    /// Short name of the YAML kind, for messages ("a mapping", "a string" …).
    pub fn kind(&self) -> &'static str {
        match self {
            Yaml::Null => "null",
            Yaml::Bool(_) => "a boolean",
            Yaml::Int(_) => "an integer",
            Yaml::Float(_) => "a number",
            Yaml::Str(_) => "a string",
            Yaml::Seq(_) => "a sequence",
            Yaml::Map(_) => "a mapping",
        }
    }
}

impl YamlNode {
    /// A node at `loc`.
    pub fn new(value: Yaml, loc: Loc) -> Self {
        YamlNode { value, loc }
    }

    /// The entries when this is a mapping.
    pub fn as_map(&self) -> Option<&[(YamlKey, YamlNode)]> {
        match &self.value {
            Yaml::Map(m) => Some(m),
            _ => None,
        }
    }

    /// The items when this is a sequence.
    pub fn as_seq(&self) -> Option<&[YamlNode]> {
        match &self.value {
            Yaml::Seq(items) => Some(items),
            _ => None,
        }
    }

    /// The text when this is a string.
    pub fn as_str(&self) -> Option<&str> {
        match &self.value {
            Yaml::Str(s) => Some(s),
            _ => None,
        }
    }

    /// First value stored under `key` when this is a mapping.
    pub fn get(&self, key: &str) -> Option<&YamlNode> {
        self.as_map()?.iter().find(|(k, _)| k.name == key).map(|(_, v)| v)
    }

    /// Converts to JSON (the form operator params are deserialized from).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match &self.value {
            Yaml::Null => J::Null,
            Yaml::Bool(b) => J::Bool(*b),
            Yaml::Int(i) => J::from(*i),
            Yaml::Float(f) => serde_json::Number::from_f64(*f).map(J::Number).unwrap_or(J::Null),
            Yaml::Str(s) => J::String(s.clone()),
            Yaml::Seq(items) => J::Array(items.iter().map(YamlNode::to_json).collect()),
            Yaml::Map(entries) => J::Object(entries.iter().map(|(k, v)| (k.name.clone(), v.to_json())).collect()),
        }
    }

    /// Builds a node tree from JSON, every node at `loc`.
    pub fn from_json(value: &serde_json::Value, loc: Loc) -> YamlNode {
        use serde_json::Value as J;
        let v = match value {
            J::Null => Yaml::Null,
            J::Bool(b) => Yaml::Bool(*b),
            J::Number(n) => match n.as_i64() {
                Some(i) => Yaml::Int(i),
                None => Yaml::Float(n.as_f64().unwrap_or(f64::NAN)),
            },
            J::String(s) => Yaml::Str(s.clone()),
            J::Array(a) => Yaml::Seq(a.iter().map(|x| YamlNode::from_json(x, loc)).collect()),
            J::Object(o) => Yaml::Map(
                o.iter().map(|(k, v)| (YamlKey { name: k.clone(), loc }, YamlNode::from_json(v, loc))).collect(),
            ),
        };
        YamlNode::new(v, loc)
    }

    /// Renders back to YAML text (used for the resolved graph in run directories).
    pub fn to_yaml_string(&self) -> String {
        serde_saphyr::to_string(&self.to_json()).unwrap_or_else(|e| format!("# cannot render: {e}\n"))
    }
}

/// Parses YAML text into a located tree. `origin` tags every location.
pub fn parse(text: &str, origin: Origin) -> Result<YamlNode, Diagnostic> {
    let options = serde_saphyr::options! {
        duplicate_keys: serde_saphyr::DuplicateKeyPolicy::PassThrough,
        strict_booleans: true,
    };
    let raw: Spanned<Raw> = serde_saphyr::from_str_with_options(text, options).map_err(|e| {
        let loc = e.location().map(|l| Loc { origin, line: l.line() as u32, col: l.column() as u32 });
        let message = strip_location_prefix(&e.without_snippet().to_string());
        Diagnostic::error(loc, format!("invalid YAML: {message}"))
            .with_help("fix the YAML syntax; strings containing `{`, `}`, `:` or `#` may need quotes")
    })?;
    Ok(convert(raw, origin))
}

/// serde-saphyr messages begin with "error: line N column M: "; we print our own location.
fn strip_location_prefix(msg: &str) -> String {
    let msg = msg.trim().trim_start_matches("error: ");
    if let Some(rest) = msg.strip_prefix("line ") {
        if let Some(idx) = rest.find(": ") {
            let head = &rest[..idx];
            if head.contains("column") {
                return strip_location_prefix(rest[idx + 2..].trim());
            }
        }
    }
    let first = msg.lines().next().unwrap_or(msg);
    // Some parser messages repeat the position at the end ("… at line 5, column 3").
    match first.rfind(" at line ") {
        Some(idx) if first[idx..].contains("column") => first[..idx].to_string(),
        _ => first.to_string(),
    }
}

fn loc_of(l: &serde_saphyr::Location, origin: Origin) -> Loc {
    Loc { origin, line: l.line() as u32, col: l.column() as u32 }
}

fn convert(raw: Spanned<Raw>, origin: Origin) -> YamlNode {
    let loc = loc_of(&raw.referenced, origin);
    let value = match raw.value {
        Raw::Null => Yaml::Null,
        Raw::Bool(b) => Yaml::Bool(b),
        Raw::Int(i) => Yaml::Int(i),
        Raw::Float(f) => Yaml::Float(f),
        Raw::Str(s) => Yaml::Str(s),
        Raw::Seq(items) => Yaml::Seq(items.into_iter().map(|x| convert(x, origin)).collect()),
        Raw::Map(entries) => Yaml::Map(
            entries
                .into_iter()
                .map(|(k, v)| (YamlKey { name: k.value, loc: loc_of(&k.referenced, origin) }, convert(v, origin)))
                .collect(),
        ),
    };
    YamlNode { value, loc }
}

/// What serde-saphyr hands us: the same shape as [`Yaml`], with saphyr's spans.
enum Raw {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Spanned<Raw>>),
    Map(Vec<(Spanned<String>, Spanned<Raw>)>),
}

impl<'de> Deserialize<'de> for Raw {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(RawVisitor)
    }
}

struct RawVisitor;

impl<'de> Visitor<'de> for RawVisitor {
    type Value = Raw;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any YAML value")
    }
    fn visit_unit<E: de::Error>(self) -> Result<Raw, E> {
        Ok(Raw::Null)
    }
    fn visit_none<E: de::Error>(self) -> Result<Raw, E> {
        Ok(Raw::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Raw, D::Error> {
        Raw::deserialize(d)
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Raw, E> {
        Ok(Raw::Bool(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Raw, E> {
        Ok(Raw::Int(v))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Raw, E> {
        Ok(i64::try_from(v).map(Raw::Int).unwrap_or(Raw::Float(v as f64)))
    }
    fn visit_i128<E: de::Error>(self, v: i128) -> Result<Raw, E> {
        Ok(i64::try_from(v).map(Raw::Int).unwrap_or(Raw::Float(v as f64)))
    }
    fn visit_u128<E: de::Error>(self, v: u128) -> Result<Raw, E> {
        Ok(i64::try_from(v).map(Raw::Int).unwrap_or(Raw::Float(v as f64)))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Raw, E> {
        Ok(Raw::Float(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Raw, E> {
        Ok(Raw::Str(v.to_string()))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<Raw, E> {
        Ok(Raw::Str(v))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Raw, A::Error> {
        let mut items = Vec::new();
        while let Some(x) = a.next_element::<Spanned<Raw>>()? {
            items.push(x);
        }
        Ok(Raw::Seq(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Raw, A::Error> {
        let mut entries = Vec::new();
        while let Some(k) = a.next_key::<Spanned<String>>()? {
            let v = a.next_value::<Spanned<Raw>>()?;
            entries.push((k, v));
        }
        Ok(Raw::Map(entries))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_locations_of_keys_and_values() {
        let t = parse("a: 1\nb:\n  c: [x, 2.5]\n", Origin::File).unwrap();
        let b = t.get("b").unwrap();
        let c = b.get("c").unwrap();
        assert_eq!(c.loc, Loc::file(3, 6));
        match &c.value {
            Yaml::Seq(items) => {
                assert_eq!(items[0].value, Yaml::Str("x".into()));
                assert_eq!(items[1].loc, Loc::file(3, 10));
                assert_eq!(items[1].value, Yaml::Float(2.5));
            }
            other => panic!("expected a sequence, got {other:?}"),
        }
        assert_eq!(t.as_map().unwrap()[1].0.loc, Loc::file(2, 1));
    }

    #[test]
    fn keeps_duplicate_keys_for_validation() {
        let t = parse("a: 1\na: 2\n", Origin::File).unwrap();
        assert_eq!(t.as_map().unwrap().len(), 2);
    }

    #[test]
    fn syntax_error_has_location_and_no_snippet_in_message() {
        let e = parse("a: [1, 2\nb: 3\n", Origin::File).unwrap_err();
        assert_eq!(e.loc.map(|l| l.line), Some(2));
        assert!(e.message.starts_with("invalid YAML: "), "{}", e.message);
        assert!(!e.message.contains('\n'), "{}", e.message);
    }

    #[test]
    fn only_yaml_1_2_booleans() {
        let t = parse("a: y\nb: no\nc: true\n", Origin::File).unwrap();
        assert_eq!(t.to_json(), serde_json::json!({"a": "y", "b": "no", "c": true}));
    }

    #[test]
    fn json_round_trip() {
        let t = parse("a: [1, 2.5, x, true, ~]\n", Origin::File).unwrap();
        let j = t.to_json();
        assert_eq!(j, serde_json::json!({"a": [1, 2.5, "x", true, null]}));
    }
}
