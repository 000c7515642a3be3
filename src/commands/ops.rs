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
                println!("{}", serde_json::to_string_pretty(&j)?);
            } else {
                print!("{}", describe_text(op.spec()));
                match cached {
                    None => println!(
                        "\ncache: outputs are stored in the node cache and reused when nothing they depend on changed"
                    ),
                    Some(why) => println!("\ncache: never cached ({why})"),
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
            Some(v) => format!("default {}", v),
        };
        out.push_str(&format!("  {}: {} ({default})\n{}\n", p.name, p.ty, wrap(&p.doc, 84, "      ")));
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
