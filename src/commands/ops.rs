//! `descry ops list` and `descry ops describe`.

use std::process::ExitCode;

use descry_graph::{OpSpec, Registry};

use crate::cli::OpsCommand;

/// Lists or describes operators.
pub fn ops(registry: &Registry, command: OpsCommand) -> anyhow::Result<ExitCode> {
    match command {
        OpsCommand::List => {
            let width = registry.names().map(str::len).max().unwrap_or(0);
            for op in registry.iter() {
                let spec = op.spec();
                let summary = spec.doc.split(". ").next().unwrap_or(&spec.doc).trim_end_matches('.');
                println!("{:width$}  v{}  {summary}", spec.name, spec.version);
            }
            Ok(ExitCode::SUCCESS)
        }
        OpsCommand::Describe { name, json } => {
            let Some(op) = registry.get(&name) else {
                let help = descry_graph::suggest::help(&name, registry.names(), "operators")
                    .unwrap_or_else(|| "see `descry ops list`".into());
                anyhow::bail!("unknown operator `{name}`; {help}");
            };
            let cached = caching(registry, op.as_ref());
            if json {
                let mut j = describe_json(op.spec());
                j["cached"] = serde_json::json!(cached.is_none());
                j["recomputed"] = serde_json::json!(descry_graph::cache::plan::recomputed(op.as_ref()));
                j["growable_params"] = serde_json::json!(op.growable_params());
                println!("{}", serde_json::to_string_pretty(&j)?);
            } else {
                print!("{}", describe_text(op.spec()));
                match cached {
                    None => println!(
                        "\ncache: outputs are stored in the node cache and reused when nothing they depend on changed"
                    ),
                    Some(why) => println!("\ncache: never cached ({why})"),
                }
                if !op.growable_params().is_empty() {
                    let names: Vec<String> = op.growable_params().iter().map(|p| format!("`{p}`")).collect();
                    println!(
                        "extend: {} may grow when `descry run --extend RUN_DIR` trains a finished run further",
                        names.join(", ")
                    );
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `None` when the node cache keeps the operator's outputs, else why not.
fn caching(registry: &descry_graph::Registry, op: &dyn descry_graph::Operator) -> Option<String> {
    if !op.cacheable() {
        return Some("the operator has side effects outside its artifact folder".into());
    }
    if descry_graph::cache::plan::recomputed(op) {
        return Some("its outputs are views of its inputs, made again whenever a node that runs needs them".into());
    }
    let missing: Vec<&str> =
        op.spec().outputs.iter().filter(|o| !registry.codecs().contains_key(o.ty.name)).map(|o| o.ty.name).collect();
    (!missing.is_empty()).then(|| format!("outputs of type {} are not cached", missing.join(", ")))
}

fn describe_text(spec: &OpSpec) -> String {
    let mut out =
        format!("{} (version {}, {})\n\n{}\n", spec.name, spec.version, spec.provider, wrap(&spec.doc, 88, ""));
    let ports = |title: &str, ports: &[descry_graph::PortSpec], inputs: bool| {
        let mut s = format!("\n{title}:\n");
        if ports.is_empty() {
            s.push_str("  (none)\n");
        }
        for p in ports {
            let req = if inputs && !p.required { ", optional" } else { "" };
            let list = if p.many { ", list: [a.out, b.out, …]" } else { "" };
            s.push_str(&format!("  {} ({}{req}{list})\n{}\n", p.name, p.ty, wrap(&p.doc, 84, "      ")));
        }
        s
    };
    out.push_str(&ports("inputs", &spec.inputs, true));
    out.push_str(&ports("outputs", &spec.outputs, false));
    out.push_str("\nparams:\n");
    if spec.params.is_empty() {
        out.push_str("  (none)\n");
    }
    for p in &spec.params {
        let default = match &p.default {
            None => "required".to_string(),
            Some(v) => format!("default {}", shown(v)),
        };
        let ty = descry_graph::params::plain_type(&p.ty);
        out.push_str(&format!("  {}: {ty} ({default})\n{}\n", p.name, wrap(&p.doc, 84, "      ")));
    }
    out
}

fn describe_json(spec: &OpSpec) -> serde_json::Value {
    let port = |p: &descry_graph::PortSpec| serde_json::json!({"name": p.name, "type": p.ty.name, "doc": p.doc, "required": p.required, "many": p.many});
    serde_json::json!({
        "name": spec.name,
        "version": spec.version,
        "provider": spec.provider,
        "doc": spec.doc,
        "inputs": spec.inputs.iter().map(port).collect::<Vec<_>>(),
        "outputs": spec.outputs.iter().map(port).collect::<Vec<_>>(),
        "params": spec.params,
    })
}

/// A default as the graph file would write it: JSON, except that a number which is a
/// float32 param's value (exactly representable as f32) is written as the shortest
/// decimal of that f32 (`0.4`, not the f64 widening `0.4000000059604645`).
fn shown(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => {
            let f = n.as_f64().unwrap_or(f64::NAN);
            let g = f as f32;
            if f64::from(g) == f && g.is_finite() {
                if g.fract() == 0.0 {
                    format!("{g:.1}")
                } else {
                    format!("{g}")
                }
            } else {
                v.to_string()
            }
        }
        Value::Array(items) => format!("[{}]", items.iter().map(shown).collect::<Vec<_>>().join(",")),
        Value::Object(map) => format!(
            "{{{}}}",
            map.iter().map(|(k, x)| format!("{}:{}", Value::String(k.clone()), shown(x))).collect::<Vec<_>>().join(",")
        ),
        _ => v.to_string(),
    }
}

/// Greedy word wrap with an indent on every line.
fn wrap(text: &str, width: usize, indent: &str) -> String {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && indent.len() + line.len() + 1 + word.len() > width {
            lines.push(format!("{indent}{line}"));
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(format!("{indent}{line}"));
    }
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::shown;
    use serde_json::json;

    #[test]
    fn float32_defaults_show_as_written() {
        assert_eq!(shown(&json!(0.4f32)), "0.4");
        assert_eq!(shown(&json!(5.0f32)), "5.0");
        assert_eq!(shown(&json!(0.1f64)), "0.1", "a float64 keeps its own shortest form");
        assert_eq!(shown(&json!([0.35f32, 2, null])), "[0.35,2,null]");
        assert_eq!(shown(&json!({"a": 0.4f32, "b": "x"})), r#"{"a":0.4,"b":"x"}"#);
    }
}
