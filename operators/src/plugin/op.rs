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

/// The operators of a native library's manifest; `fingerprint` (the library's digest)
/// identifies their code in cache keys, so a rebuilt plugin is a new one.
pub(crate) fn from_manifest(
    text: &str,
    library: &Arc<Library>,
    fingerprint: &str,
) -> Result<Vec<PluginOperator>, String> {
    let provider = format!("plugin {}", library.path.display());
    Ok(specs_from_manifest(text, &provider)?
        .into_iter()
        .enumerate()
        .map(|(index, spec)| PluginOperator {
            spec,
            index: index as u32,
            library: library.clone(),
            fingerprint: fingerprint.to_string(),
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
                let ty = descry_graph::params::ParamType::parse(&p.ty);
                if let Err(why) = ty.check(v) {
                    issues.push(ParamIssue::at(&p.name, format!("`{}` must be {}, {why}", p.name, ty.plain())));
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
