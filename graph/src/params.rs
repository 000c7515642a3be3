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

/// A param's Rust type (as `op_params!` records it) in words for people: `path`,
/// `integer ≥ 0`, `list of 2 integers ≥ 0`, `map of strings`, `path, optional`; a named type
/// of its own (an enum) is `name` (its doc lists the names).
pub fn plain_type(rust: &str) -> String {
    let t = rust.trim().replace(' ', "");
    let inner = |prefix: &str| t.strip_prefix(prefix).and_then(|r| r.strip_suffix('>')).map(str::to_string);
    if let Some(x) = inner("Option<") {
        return format!("{}, optional", plain_type(&x));
    }
    if let Some(x) = inner("Vec<") {
        return format!("list of {}", plural(&plain_type(&x)));
    }
    if let Some(kv) = inner("BTreeMap<").or_else(|| inner("HashMap<")) {
        let value = kv.split_once(',').map_or(kv.clone(), |(_, v)| v.to_string());
        return format!("map of {}", plural(&plain_type(&value)));
    }
    if let Some((item, n)) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')).and_then(|r| r.split_once(';')) {
        return format!("list of {n} {}", plural(&plain_type(item)));
    }
    let last = t.rsplit("::").next().unwrap_or(&t);
    match last {
        "PathBuf" | "Path" => "path".into(),
        "String" | "str" => "string".into(),
        "bool" => "true or false".into(),
        "f32" | "f64" => "number".into(),
        "u8" | "u16" | "u32" | "u64" | "usize" => "integer ≥ 0".into(),
        "i8" | "i16" | "i32" | "i64" | "isize" | "int" => "integer".into(),
        "float" => "number".into(),
        "boolean" => "true or false".into(),
        // A plugin manifest's own word (`value`, `number`, …) stays as it is.
        other if other.chars().next().is_some_and(|c| c.is_ascii_lowercase()) => other.to_string(),
        _ => "name".into(),
    }
}

/// The plural of a [`plain_type`] phrase's head noun (`integer ≥ 0` → `integers ≥ 0`).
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
}
