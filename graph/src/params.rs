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
        let help = field.map(|d| format!("`{}` is {}: {}", d.name, d.ty, d.doc));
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
}
