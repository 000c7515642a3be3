//! The table a run prints at its end: one row per node, at most 100 columns wide (outputs
//! wrap onto lines of their own), with durations a person reads at a glance.

use descry_graph::scheduler::{CacheUse, NodeStatus};
use descry_graph::RunReport;

/// The widest line the table prints.
const WIDTH: usize = 100;

/// A duration in milliseconds as `0.4 ms`, `54.9 s`, `2 min 17 s` or `1 h 05 min`.
pub fn duration(ms: f64) -> String {
    let s = ms / 1e3;
    if ms < 1e3 {
        format!("{ms:.1} ms")
    } else if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!("{} h {:02} min", (s / 3600.0) as u64, ((s % 3600.0) / 60.0) as u64)
    }
}

/// `text` cut into lines of at most `width` characters at spaces (a longer word stands alone).
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    lines
}

/// The table's lines.
pub fn lines(report: &RunReport) -> Vec<String> {
    let w = report.nodes.iter().map(|n| n.id.chars().count()).max().unwrap_or(4).max(4);
    let o = report.nodes.iter().map(|n| n.op.chars().count()).max().unwrap_or(2).max(2);
    let mut out = vec![format!("{:w$}  {:o$}  {:9}  {:>10}  {:10}  outputs", "node", "op", "status", "wall", "cache")];
    let left = w + o + 9 + 10 + 10 + 10;
    // Outputs sit beside the row when there is room, else on indented lines below it.
    let (indent, room) = if left + 30 <= WIDTH { (left, WIDTH - left) } else { (4, WIDTH - 4) };
    for n in &report.nodes {
        let status = match n.status {
            NodeStatus::Succeeded => "ok",
            NodeStatus::Failed => "FAILED",
            NodeStatus::Cancelled => "cancelled",
        };
        let wall = n.wall_ms.map(duration).unwrap_or_else(|| "-".into());
        let cache = n.cache.map_or("-", CacheUse::name);
        let row = format!("{:w$}  {:o$}  {status:9}  {wall:>10}  {cache:10}", n.id, n.op);
        let outputs: Vec<String> = n.outputs.iter().map(|(k, v)| format!("{k}: {v}")).collect();
        let wrapped: Vec<String> = outputs.iter().flat_map(|t| wrap(t, room)).collect();
        match wrapped.split_first() {
            Some((first, rest)) if indent == left => {
                out.push(format!("{row}  {first}"));
                out.extend(rest.iter().map(|l| format!("{:indent$}{l}", "")));
            }
            _ => {
                out.push(row.trim_end().to_string());
                out.extend(wrapped.iter().filter(|l| !l.is_empty()).map(|l| format!("{:indent$}{l}", "")));
            }
        }
    }
    for (node, reason) in &report.cache_corrupt {
        out.push(format!("cache: the entry of `{node}` was corrupt ({reason}); recomputed"));
    }
    out.push(format!(
        "total {} on {} thread(s); {} of {} nodes from the cache",
        duration(report.wall_ms),
        report.threads,
        report.cache_hits(),
        report.nodes.len()
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_well() {
        assert_eq!(duration(0.42), "0.4 ms");
        assert_eq!(duration(54_912.0), "54.9 s");
        assert_eq!(duration(137_482.0), "2 min 17 s");
        assert_eq!(duration(3_900_000.0), "1 h 05 min");
    }

    #[test]
    fn long_outputs_wrap_within_the_width() {
        let text = "eval: ours, other background: 10 pairs, 4806 queries, false positives image 4.84 ± 0.75 %";
        let lines = wrap(text, 40);
        assert!(lines.len() > 1 && lines.iter().all(|l| l.chars().count() <= 40), "{lines:?}");
        assert_eq!(lines.join(" "), text);
    }
}
