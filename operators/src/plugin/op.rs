//! A plugin operator as a descry [`Operator`]: spec from the manifest, params checked
//! against it, `run` across the C ABI.

use std::ffi::{CStr, CString};
use std::sync::Arc;

use descry_graph::operator::{BoundOperator, OpSpec};
use descry_graph::params::{ParamDoc, ParamIssue};
use descry_graph::{Inputs, NodeContext, OpError, Operator, Outputs, PortSpec, ValueType};
use descry_plugin::abi::RawList;

use super::convert::{from_buffers, to_buffers, value_type, Owned};
use super::Library;

/// An operator provided by a plugin library.
pub struct PluginOperator {
    spec: OpSpec,
    index: u32,
    library: Arc<Library>,
    fingerprint: String,
}

fn port(v: &serde_json::Value, what: &str) -> Result<PortSpec, String> {
    let name = v["name"].as_str().ok_or_else(|| format!("a port of {what} has no name"))?;
    let ty_name = v["type"].as_str().ok_or_else(|| format!("port `{name}` of {what} has no type"))?;
    let ty: ValueType = value_type(ty_name).ok_or_else(|| {
        format!("port `{name}` of {what} has type `{ty_name}`; plugins exchange frames, masks, flow or descriptors")
    })?;
    let doc = v["doc"].as_str().unwrap_or_default();
    if doc.trim().is_empty() {
        return Err(format!("port `{name}` of {what} has no doc"));
    }
    let mut p = PortSpec::new(name, ty, doc);
    p.required = v["required"].as_bool().unwrap_or(true);
    Ok(p)
}

/// The operator specs of a manifest (the native and the exec format are the same).
pub(crate) fn specs_from_manifest(text: &str, provider: &str) -> Result<Vec<OpSpec>, String> {
    let m: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("manifest is not JSON: {e}"))?;
    let ops = m["operators"].as_array().ok_or("manifest has no `operators` list")?;
    if ops.is_empty() {
        return Err("the plugin provides no operators".into());
    }
    ops.iter()
        .map(|o| {
            let name = o["name"].as_str().ok_or("an operator has no name")?.to_string();
            let what = format!("`{name}`");
            let doc = o["doc"].as_str().unwrap_or_default().to_string();
            if doc.trim().is_empty() {
                return Err(format!("{what} has no doc"));
            }
            let ports = |key: &str| -> Result<Vec<PortSpec>, String> {
                o[key].as_array().map_or(Ok(Vec::new()), |a| a.iter().map(|p| port(p, &what)).collect())
            };
            let (inputs, outputs) = (ports("inputs")?, ports("outputs")?);
            if outputs.is_empty() {
                return Err(format!("{what} has no outputs"));
            }
            let params = o["params"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|p| {
                            let pname = p["name"].as_str().ok_or_else(|| format!("a param of {what} has no name"))?;
                            Ok(ParamDoc {
                                name: pname.to_string(),
                                ty: p["type"].as_str().unwrap_or("value").to_string(),
                                default: (!p["default"].is_null()).then(|| p["default"].clone()),
                                doc: p["doc"].as_str().unwrap_or_default().to_string(),
                            })
                        })
                        .collect::<Result<Vec<_>, String>>()
                })
                .transpose()?
                .unwrap_or_default();
            Ok(OpSpec {
                name,
                version: o["version"].as_u64().unwrap_or(1) as u32,
                doc,
                inputs,
                outputs,
                params,
                provider: provider.to_string(),
            })
        })
        .collect()
}

/// The operators of a native library's manifest.
pub(crate) fn from_manifest(text: &str, library: &Arc<Library>) -> Result<Vec<PluginOperator>, String> {
    let provider = format!("plugin {}", library.path.display());
    // The library's content identifies its code in cache keys (a rebuilt plugin is a new one).
    let fingerprint = descry_graph::cache::key::file_sha256(&library.path)
        .map_err(|e| format!("cannot read `{}`: {e}", library.path.display()))?;
    Ok(specs_from_manifest(text, &provider)?
        .into_iter()
        .enumerate()
        .map(|(index, spec)| PluginOperator {
            spec,
            index: index as u32,
            library: library.clone(),
            fingerprint: fingerprint.clone(),
        })
        .collect())
}

/// Checks `params` against a plugin operator's declared params: unknown names and
/// missing required ones are issues; defaults are filled in.
pub(crate) fn complete_params(spec: &OpSpec, params: &serde_json::Value) -> Result<serde_json::Value, Vec<ParamIssue>> {
    let empty = serde_json::Map::new();
    let given = match params {
        serde_json::Value::Null => &empty,
        serde_json::Value::Object(m) => m,
        _ => return Err(vec![ParamIssue::at("", "params must be a mapping")]),
    };
    let mut issues = Vec::new();
    for key in given.keys() {
        if !spec.params.iter().any(|p| &p.name == key) {
            let known: Vec<&str> = spec.params.iter().map(|p| p.name.as_str()).collect();
            issues.push(ParamIssue::at(
                key,
                format!("unknown param `{key}` (`{}` takes: {})", spec.name, known.join(", ")),
            ));
        }
    }
    let mut full = serde_json::Map::new();
    for p in &spec.params {
        match (given.get(&p.name), &p.default) {
            (Some(v), _) => {
                if let Err(why) = check_type(&p.ty, v) {
                    let plain = descry_graph::params::plain_type(&p.ty);
                    issues.push(ParamIssue::at(&p.name, format!("`{}` must be {plain}, {why}", p.name)));
                }
                full.insert(p.name.clone(), v.clone());
            }
            (None, Some(d)) => {
                full.insert(p.name.clone(), d.clone());
            }
            (None, None) => issues.push(ParamIssue::at(&p.name, format!("missing required param `{}`", p.name))),
        }
    }
    if issues.is_empty() {
        Ok(serde_json::Value::Object(full))
    } else {
        Err(issues)
    }
}

/// Checks `value` against a plugin param's declared type: the Rust-like names the manifest
/// format uses (`u32`, `i64`, `f32`, `bool`, `String`, `PathBuf`, `Option<…>`, `Vec<…>`,
/// `[T; N]`) and the words `int`, `float`, `number`, `string`, `bool`; any other type
/// (`value`, a name of the plugin's own) takes any value.
fn check_type(ty: &str, value: &serde_json::Value) -> Result<(), String> {
    use serde_json::Value as J;
    let t = ty.trim().replace(' ', "");
    let found = |v: &J| match v {
        J::Null => "found null".to_string(),
        J::Bool(b) => format!("found {b}"),
        J::Number(n) => format!("found {n}"),
        J::String(s) => format!("found the string {s:?}"),
        J::Array(_) => "found a list".to_string(),
        J::Object(_) => "found a mapping".to_string(),
    };
    if let Some(inner) = t.strip_prefix("Option<").and_then(|r| r.strip_suffix('>')) {
        return if value.is_null() { Ok(()) } else { check_type(inner, value) };
    }
    let list_of = |inner: &str, n: Option<usize>| -> Result<(), String> {
        let J::Array(items) = value else { return Err(found(value)) };
        if let Some(n) = n.filter(|&n| n != items.len()) {
            return Err(format!("found a list of {}, not {n}", items.len()));
        }
        items.iter().try_for_each(|item| check_type(inner, item))
    };
    if let Some(inner) = t.strip_prefix("Vec<").and_then(|r| r.strip_suffix('>')) {
        return list_of(inner, None);
    }
    if let Some((inner, n)) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')).and_then(|r| r.split_once(';')) {
        return list_of(inner, n.parse().ok());
    }
    let ok = match t.rsplit("::").next().unwrap_or(&t) {
        "u8" | "u16" | "u32" | "u64" | "usize" => value.as_u64().is_some(),
        "i8" | "i16" | "i32" | "i64" | "isize" | "int" | "integer" => value.as_i64().is_some(),
        "f32" | "f64" | "float" | "number" => value.is_number(),
        "bool" | "boolean" => value.is_boolean(),
        "String" | "string" | "PathBuf" | "path" => value.is_string(),
        _ => true,
    };
    if ok {
        Ok(())
    } else {
        Err(found(value))
    }
}

impl Operator for PluginOperator {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }

    fn fingerprint(&self) -> Option<String> {
        Some(self.fingerprint.clone())
    }

    fn bind(&self, params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        let params = complete_params(&self.spec, params)?;
        let text = CString::new(params.to_string()).map_err(|_| vec![ParamIssue::at("", "params contain a NUL")])?;
        Ok(Box::new(BoundPlugin {
            params,
            text,
            index: self.index,
            library: self.library.clone(),
            outputs: self.spec.outputs.clone(),
            inputs: self.spec.inputs.clone(),
        }))
    }
}

struct BoundPlugin {
    params: serde_json::Value,
    text: CString,
    index: u32,
    library: Arc<Library>,
    inputs: Vec<PortSpec>,
    outputs: Vec<PortSpec>,
}

impl BoundOperator for BoundPlugin {
    fn params(&self) -> serde_json::Value {
        self.params.clone()
    }

    /// The plugin interface passes no seed: a plugin that draws random numbers takes its
    /// seed as a param, which is part of the cache key.
    fn uses_seed(&self) -> bool {
        false
    }

    fn run(&self, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        ctx.check_cancelled()?;
        let mut owned: Vec<Owned> = Vec::with_capacity(self.inputs.len());
        for p in &self.inputs {
            owned.push(match inputs.value(&p.name)? {
                Some(v) => to_buffers(v)?,
                None => Owned::default(),
            });
        }
        let lists: Vec<RawList> = owned.iter().map(Owned::list).collect();
        let raw = unsafe { &*self.library.plugin };
        // The plugin's runtime catches panics; the result is copied, then freed by the plugin.
        let result = unsafe { (raw.run)(self.index, self.text.as_ptr(), lists.as_ptr(), lists.len()) };
        let copied = (|| {
            if !result.error.is_null() {
                let message = unsafe { CStr::from_ptr(result.error) }.to_string_lossy().into_owned();
                return Err(OpError::failed(format!("plugin operator failed: {message}")));
            }
            if result.count != self.outputs.len() {
                return Err(OpError::failed(format!(
                    "plugin operator bug: it returned {} output lists for {} output ports",
                    result.count,
                    self.outputs.len()
                )));
            }
            let lists = unsafe { std::slice::from_raw_parts(result.ports, result.count) };
            let mut out = Outputs::new();
            for (port, list) in self.outputs.iter().zip(lists) {
                if list.count == 0 && !port.required {
                    continue;
                }
                let value = unsafe { from_buffers(port, list) }?;
                out.set(&port.name, value);
            }
            Ok(out)
        })();
        unsafe { (raw.free)(result) };
        copied
    }
}

#[cfg(test)]
mod type_tests {
    use super::check_type;
    use serde_json::json;

    #[test]
    fn plugin_params_are_checked_against_their_declared_types() {
        assert!(check_type("u32", &json!(8)).is_ok());
        assert_eq!(check_type("u32", &json!(-1)).unwrap_err(), "found -1");
        assert_eq!(check_type("u32", &json!("8")).unwrap_err(), "found the string \"8\"");
        assert!(check_type("f32", &json!(1)).is_ok());
        assert!(check_type("Option<f32>", &json!(null)).is_ok());
        assert!(check_type("[u32; 2]", &json!([1, 2])).is_ok());
        assert_eq!(check_type("[u32;2]", &json!([1])).unwrap_err(), "found a list of 1, not 2");
        assert!(check_type("Vec<String>", &json!(["a", 3])).is_err());
        assert!(check_type("value", &json!({"any": 1})).is_ok());
    }
}
