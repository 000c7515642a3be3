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
            if json {
                println!("{}", serde_json::to_string_pretty(&describe_json(op.spec()))?);
            } else {
                print!("{}", describe_text(op.spec()));
            }
            Ok(ExitCode::SUCCESS)
        }
    }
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
