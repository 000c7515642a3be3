//! Graph export for `descry graph`: Mermaid flowcharts and Graphviz dot.

use crate::validate::Plan;

/// Output format of [`export`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// A Mermaid `flowchart LR`.
    Mermaid,
    /// A Graphviz `digraph`.
    Dot,
}

/// Renders the plan's nodes (id and operator) and wires (`output → input : type`).
pub fn export(plan: &Plan, format: Format) -> String {
    let mut out = String::new();
    match format {
        Format::Mermaid => {
            out.push_str("flowchart LR\n");
            for n in &plan.nodes {
                out.push_str(&format!("  {}[\"{}<br/><small>{}</small>\"]\n", n.id, n.id, n.op.spec().name));
            }
            for (i, n) in plan.nodes.iter().enumerate() {
                for w in &n.wires {
                    let from = &plan.nodes[w.from];
                    let out_port = &from.op.spec().outputs[w.from_port];
                    let in_port = &n.op.spec().inputs[w.port];
                    out.push_str(&format!(
                        "  {} -->|\"{} → {} : {}\"| {}\n",
                        from.id, out_port.name, in_port.name, out_port.ty, plan.nodes[i].id
                    ));
                }
            }
        }
        Format::Dot => {
            out.push_str(&format!("digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box];\n", plan.spec.name));
            for n in &plan.nodes {
                out.push_str(&format!("  \"{}\" [label=\"{}\\n{}\"];\n", n.id, n.id, n.op.spec().name));
            }
            for n in &plan.nodes {
                for w in &n.wires {
                    let from = &plan.nodes[w.from];
                    let out_port = &from.op.spec().outputs[w.from_port];
                    let in_port = &n.op.spec().inputs[w.port];
                    out.push_str(&format!(
                        "  \"{}\" -> \"{}\" [label=\"{} → {}\\n{}\"];\n",
                        from.id, n.id, out_port.name, in_port.name, out_port.ty
                    ));
                }
            }
            out.push_str("}\n");
        }
    }
    out
}
