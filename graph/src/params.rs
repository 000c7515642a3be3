//! Typed operator parameters: serde structs with defaults and a doc per field.
//!
//! Declare them with [`op_params!`]; the macro writes the struct (`deny_unknown_fields`,
//! defaults), its `Default`, and the [`ParamDoc`] table that `descry ops describe` prints,
//! so each param is documented in exactly one place.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Documentation of one parameter.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ParamDoc {
    /// Field name as written in YAML.
    pub name: String,
    /// Rust type of the field, e.g. `u32`, `[u32; 2]`, `Option<PathBuf>`.
    pub ty: String,
    /// Default value; `None` when the param is required.
    pub default: Option<serde_json::Value>,
    /// What the param does.
    pub doc: String,
}

impl ParamDoc {
    /// True when the graph must give this param.
    pub fn required(&self) -> bool {
        self.default.is_none()
    }
}

/// A typed params struct of an operator.
pub trait OpParams: DeserializeOwned + Serialize + Default + Send + Sync + 'static {
    /// Docs of every field, in declaration order.
    fn docs() -> Vec<ParamDoc>;
}

/// Operators without params use `()`.
impl OpParams for () {
    fn docs() -> Vec<ParamDoc> {
        Vec::new()
    }
}

/// One step of a path into a params document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PathSeg {
    /// A mapping key.
    Key(String),
    /// A sequence index.
    Index(usize),
}

/// A problem with a node's params; the validator turns `path` into a YAML location.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamIssue {
    /// Where in the params document (empty: the params as a whole).
    pub path: Vec<PathSeg>,
    /// What is wrong.
    pub message: String,
    /// What to do.
    pub help: Option<String>,
    /// The key at `path` is itself wrong (point at the key, not its value).
    pub on_key: bool,
}

impl ParamIssue {
    /// An issue with the param `name`.
    pub fn at(name: &str, message: impl Into<String>) -> Self {
        ParamIssue { path: vec![PathSeg::Key(name.to_string())], message: message.into(), help: None, on_key: false }
    }

    /// Adds a hint.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

/// Deserializes `P` from JSON, turning serde's error into a located, readable issue.
pub fn decode<P: OpParams>(value: &serde_json::Value) -> Result<P, Vec<ParamIssue>> {
    let docs = P::docs();
    let mut issues = Vec::new();
    match value {
        serde_json::Value::Object(map) => {
            for d in docs.iter().filter(|d| d.required()) {
                if !map.contains_key(&d.name) {
                    issues.push(ParamIssue {
                        path: Vec::new(),
                        message: format!("missing required param `{}`", d.name),
                        help: Some(format!("add `{}: …` under `params` ({})", d.name, d.doc)),
                        on_key: false,
                    });
                }
            }
            for key in map.keys() {
                if !docs.iter().any(|d| &d.name == key) {
                    let help = crate::suggest::help(key, docs.iter().map(|d| d.name.as_str()), "params");
                    issues.push(ParamIssue {
                        path: vec![PathSeg::Key(key.clone())],
                        message: format!("unknown param `{key}`"),
                        help: help.or_else(|| Some("this operator takes no params".into())),
                        on_key: true,
                    });
                }
            }
        }
        _ => issues.push(ParamIssue {
            path: Vec::new(),
            message: "params must be a mapping".into(),
            help: None,
            on_key: false,
        }),
    }
    if !issues.is_empty() {
        return Err(issues);
    }
    serde_path_to_error::deserialize::<_, P>(value).map_err(|e| {
        let path = e
            .path()
            .iter()
            .filter_map(|seg| match seg {
                serde_path_to_error::Segment::Map { key } => Some(PathSeg::Key(key.clone())),
                serde_path_to_error::Segment::Seq { index } => Some(PathSeg::Index(*index)),
                _ => None,
            })
            .collect::<Vec<_>>();
        let field = match path.first() {
            Some(PathSeg::Key(k)) => docs.iter().find(|d| &d.name == k),
            _ => None,
        };
        let help = field.map(|d| format!("`{}` ({}): {}", d.name, plain_type(&d.ty), d.doc));
        vec![ParamIssue { path, message: format!("bad param: {}", e.inner()), help, on_key: false }]
    })
}

/// Declares an operator's params struct with a doc, type and default per field.
///
/// ```
/// descry_graph::op_params! {
///     /// Params of a blur.
///     pub struct BlurParams {
///         /// Standard deviation of the Gaussian, in pixels.
///         sigma: f32 = 1.5,
///         /// Where to read from (required: no default).
///         dir: std::path::PathBuf,
///     }
/// }
/// use descry_graph::params::OpParams;
/// assert_eq!(BlurParams::docs()[0].default, Some(serde_json::json!(1.5)));
/// assert!(BlurParams::docs()[1].required());
/// ```
#[macro_export]
macro_rules! op_params {
    (
        $(#[doc = $sdoc:literal])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $fdoc:literal])+
                $field:ident : $ty:ty $(= $default:expr)?
            ),* $(,)?
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(default, deny_unknown_fields)]
        $vis struct $name {
            $(
                $(#[doc = $fdoc])+
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $crate::op_params!(@default $($default)?), )* }
            }
        }

        impl $crate::params::OpParams for $name {
            fn docs() -> Vec<$crate::params::ParamDoc> {
                let defaults = serde_json::to_value(<$name as Default>::default())
                    .unwrap_or(serde_json::Value::Null);
                vec![$(
                    $crate::params::ParamDoc {
                        name: stringify!($field).to_string(),
                        ty: stringify!($ty).replace(' ', ""),
                        default: if $crate::op_params!(@required $($default)?) {
                            None
                        } else {
                            Some(defaults.get(stringify!($field)).cloned().unwrap_or(serde_json::Value::Null))
                        },
                        doc: [$($fdoc),+].iter().map(|l: &&str| l.trim()).collect::<Vec<_>>().join(" "),
                    },
                )*]
            }
        }
    };
    (@default) => { Default::default() };
    (@default $e:expr) => { $e };
    (@required) => { true };
    (@required $e:expr) => { false };
}

/// A param's declared type, parsed from the Rust-like names `op_params!` records and plugin
/// manifests use (`u32`, `Option<PathBuf>`, `[u32; 2]`, `Vec<String>`, `BTreeMap<K, V>`,
/// and the words `int`, `float`, `number`, `string`, `path`, `bool`).
#[derive(Clone, Debug, PartialEq)]
pub enum ParamType {
    /// `Option<T>`: T or null.
    Optional(Box<ParamType>),
    /// `Vec<T>`, or `[T; N]` with its count as written.
    List(Box<ParamType>, Option<String>),
    /// `BTreeMap<K, V>` / `HashMap<K, V>`: a mapping to V.
    Map(Box<ParamType>),
    /// A file or folder path.
    Path,
    /// A string.
    Str,
    /// true or false.
    Bool,
    /// Any number.
    Number,
    /// An integer ≥ 0.
    Unsigned,
    /// An integer.
    Integer,
    /// A plugin manifest's own lowercase word (`value`, …): any value.
    Word(String),
    /// A named type of its own (an enum): any value here, its doc lists the names.
    Named,
}

impl ParamType {
    /// Parses a declared type.
    pub fn parse(declared: &str) -> ParamType {
        let t = declared.trim().replace(' ', "");
        let inner = |prefix: &str| t.strip_prefix(prefix).and_then(|r| r.strip_suffix('>')).map(str::to_string);
        if let Some(x) = inner("Option<") {
            return ParamType::Optional(Box::new(ParamType::parse(&x)));
        }
        if let Some(x) = inner("Vec<") {
            return ParamType::List(Box::new(ParamType::parse(&x)), None);
        }
        if let Some(kv) = inner("BTreeMap<").or_else(|| inner("HashMap<")) {
            let value = kv.split_once(',').map_or(kv.clone(), |(_, v)| v.to_string());
            return ParamType::Map(Box::new(ParamType::parse(&value)));
        }
        if let Some((item, n)) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')).and_then(|r| r.split_once(';')) {
            return ParamType::List(Box::new(ParamType::parse(item)), Some(n.to_string()));
        }
        match t.rsplit("::").next().unwrap_or(&t) {
            "PathBuf" | "Path" | "path" => ParamType::Path,
            "String" | "str" | "string" => ParamType::Str,
            "bool" | "boolean" => ParamType::Bool,
            "f32" | "f64" | "float" | "number" => ParamType::Number,
            "u8" | "u16" | "u32" | "u64" | "usize" => ParamType::Unsigned,
            "i8" | "i16" | "i32" | "i64" | "isize" | "int" | "integer" => ParamType::Integer,
            other if other.chars().next().is_some_and(|c| c.is_ascii_lowercase()) => ParamType::Word(other.into()),
            _ => ParamType::Named,
        }
    }

    /// The type in words for people: `path, optional`, `list of 2 integers ≥ 0`.
    pub fn plain(&self) -> String {
        match self {
            ParamType::Optional(x) => format!("{}, optional", x.plain()),
            ParamType::List(x, None) => format!("list of {}", plural(&x.plain())),
            ParamType::List(x, Some(n)) => format!("list of {n} {}", plural(&x.plain())),
            ParamType::Map(v) => format!("map of {}", plural(&v.plain())),
            ParamType::Path => "path".into(),
            ParamType::Str => "string".into(),
            ParamType::Bool => "true or false".into(),
            ParamType::Number => "number".into(),
            ParamType::Unsigned => "integer ≥ 0".into(),
            ParamType::Integer => "integer".into(),
            ParamType::Word(w) => w.clone(),
            ParamType::Named => "name".into(),
        }
    }

    /// Checks a JSON value against the type; the error says what was found. Maps, named
    /// types and plugin words take any value.
    pub fn check(&self, value: &serde_json::Value) -> Result<(), String> {
        use serde_json::Value as J;
        let found = |v: &J| match v {
            J::Null => "found null".to_string(),
            J::Bool(b) => format!("found {b}"),
            J::Number(n) => format!("found {n}"),
            J::String(s) => format!("found the string {s:?}"),
            J::Array(_) => "found a list".to_string(),
            J::Object(_) => "found a mapping".to_string(),
        };
        let ok = match self {
            ParamType::Optional(_) if value.is_null() => true,
            ParamType::Optional(x) => return x.check(value),
            ParamType::List(x, n) => {
                let J::Array(items) = value else { return Err(found(value)) };
                if let Some(n) = n.as_deref().and_then(|n| n.parse::<usize>().ok()).filter(|&n| n != items.len()) {
                    return Err(format!("found a list of {}, not {n}", items.len()));
                }
                return items.iter().try_for_each(|item| x.check(item));
            }
            ParamType::Unsigned => value.as_u64().is_some(),
            ParamType::Integer => value.as_i64().is_some(),
            ParamType::Number => value.is_number(),
            ParamType::Bool => value.is_boolean(),
            ParamType::Path | ParamType::Str => value.is_string(),
            ParamType::Map(_) | ParamType::Word(_) | ParamType::Named => true,
        };
        if ok {
            Ok(())
        } else {
            Err(found(value))
        }
    }
}

/// A param's declared type in words for people ([`ParamType::plain`]): `path`,
/// `integer ≥ 0`, `list of 2 integers ≥ 0`, `map of strings`, `path, optional`; a named type
/// of its own (an enum) is `name` (its doc lists the names).
pub fn plain_type(declared: &str) -> String {
    ParamType::parse(declared).plain()
}

/// The plural of a [`ParamType::plain`] phrase's head noun (`integer ≥ 0` → `integers ≥ 0`).
fn plural(phrase: &str) -> String {
    let (head, rest) = phrase.split_once(' ').map_or((phrase, ""), |(h, r)| (h, r));
    let head = match head {
        "true" => return "trues or falses".into(),
        "list" | "map" => return format!("{head}s {rest}").trim_end().to_string(),
        "path" | "string" | "number" | "integer" | "name" => format!("{head}s"),
        other => other.to_string(),
    };
    if rest.is_empty() {
        head
    } else {
        format!("{head} {rest}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::op_params! {
        /// Test params.
        pub struct TestParams {
            /// Window size.
            winsize: u32 = 15,
            /// Output size
            /// (width, height).
            size: Option<[u32; 2]> = None,
            /// Required path.
            dir: String,
        }
    }

    #[test]
    fn docs_carry_types_defaults_and_required() {
        let docs = TestParams::docs();
        assert_eq!(docs[0].ty, "u32");
        assert_eq!(docs[0].default, Some(serde_json::json!(15)));
        assert_eq!(docs[1].doc, "Output size (width, height).");
        assert_eq!(docs[1].ty, "Option<[u32;2]>");
        assert!(docs[2].required());
    }

    #[test]
    fn decode_reports_unknown_missing_and_type_errors_with_paths() {
        let e = decode::<TestParams>(&serde_json::json!({"winsiz": 3})).unwrap_err();
        assert!(e.iter().any(|i| i.message == "missing required param `dir`"));
        let unknown = e.iter().find(|i| i.message == "unknown param `winsiz`").unwrap();
        assert_eq!(unknown.help.as_deref(), Some("did you mean `winsize`?"));

        let e = decode::<TestParams>(&serde_json::json!({"dir": "x", "size": [1, "a"]})).unwrap_err();
        assert_eq!(e[0].path, vec![PathSeg::Key("size".into()), PathSeg::Index(1)]);
        assert!(e[0].message.contains("invalid type"), "{}", e[0].message);

        let ok = decode::<TestParams>(&serde_json::json!({"dir": "x"})).unwrap();
        assert_eq!(ok.winsize, 15);
    }

    #[test]
    fn types_read_as_words() {
        for (rust, plain) in [
            ("Option<PathBuf>", "path, optional"),
            ("Option<std::path::PathBuf>", "path, optional"),
            ("[u32;2]", "list of 2 integers ≥ 0"),
            ("BTreeMap<String,String>", "map of strings"),
            ("Vec<f32>", "list of numbers"),
            ("usize", "integer ≥ 0"),
            ("crate::learn::backend::Backend", "name"),
            ("Option<[u32;2]>", "list of 2 integers ≥ 0, optional"),
            ("bool", "true or false"),
        ] {
            assert_eq!(super::plain_type(rust), plain, "{rust}");
        }
    }

    #[test]
    fn values_are_checked_against_their_declared_types() {
        use serde_json::json;
        let check = |ty: &str, v: serde_json::Value| super::ParamType::parse(ty).check(&v);
        assert!(check("u32", json!(8)).is_ok());
        assert_eq!(check("u32", json!(-1)).unwrap_err(), "found -1");
        assert_eq!(check("u32", json!("8")).unwrap_err(), "found the string \"8\"");
        assert!(check("f32", json!(1)).is_ok());
        assert!(check("Option<f32>", json!(null)).is_ok());
        assert!(check("[u32; 2]", json!([1, 2])).is_ok());
        assert_eq!(check("[u32;2]", json!([1])).unwrap_err(), "found a list of 1, not 2");
        assert!(check("Vec<String>", json!(["a", 3])).is_err());
        assert!(check("value", json!({"any": 1})).is_ok());
    }
}
