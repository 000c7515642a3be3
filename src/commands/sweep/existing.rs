//! What a sweep directory already holds, set against what the sweep asks for now: a
//! variant's earlier run may be skipped or resumed only when its resolved graph (and its
//! `--only` list) is the one this sweep would run; anything else is refused before the
//! sweep writes a byte, unless `--overwrite` says to replace it.

use std::path::{Path, PathBuf};

use descry_graph::sweep::Variant;

/// The state of one variant's run directory.
#[derive(Clone, Debug, PartialEq)]
pub enum Existing {
    /// No earlier run (no `run.json`).
    Fresh,
    /// An earlier run of exactly this variant, with its recorded status.
    Same(String),
    /// An earlier run of another graph: why it is not this variant.
    Differs(String),
}

impl Existing {
    /// The word for a dry run's listing.
    pub fn label(&self) -> &str {
        match self {
            Existing::Fresh => "to run",
            Existing::Same(status) => status,
            Existing::Differs(_) => "differs",
        }
    }
}

/// Where two resolved graphs first differ, for a message: `line N: was `…`, now `…``.
fn first_difference(before: &str, now: &str) -> String {
    let (a, b): (Vec<&str>, Vec<&str>) = (before.lines().collect(), now.lines().collect());
    let i = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(a.len().min(b.len()));
    let show = |l: Option<&&str>| l.map_or("(end of file)".to_string(), |l| format!("`{}`", l.trim()));
    format!("its graph.yaml differs at line {}: was {}, now {}", i + 1, show(a.get(i)), show(b.get(i)))
}

/// Compares the run in `dir` with the variant's resolved graph and `--only` list.
pub fn state(dir: &Path, resolved: &str, only: &[String]) -> Existing {
    let Some(record) = super::results::record(dir) else { return Existing::Fresh };
    let status = record["status"].as_str().unwrap_or("unknown").to_string();
    let before = match std::fs::read_to_string(dir.join("graph.yaml")) {
        Ok(text) => text,
        Err(e) => return Existing::Differs(format!("its graph.yaml cannot be read ({e})")),
    };
    if before != resolved {
        return Existing::Differs(first_difference(&before, resolved));
    }
    let ran: Vec<String> = match record["only"].as_array() {
        Some(list) => list.iter().filter_map(|v| v.as_str().map(str::to_string)).collect(),
        None => Vec::new(),
    };
    if ran != only {
        return Existing::Differs(format!("it ran with --only [{}], now [{}]", ran.join(","), only.join(",")));
    }
    Existing::Same(status)
}

/// Run directories in `out` named like variants (`v000`, …) that this sweep does not have.
pub fn strays(out: &Path, variants: &[Variant]) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(out) else { return Vec::new() };
    let mut found: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let index = name.strip_prefix('v').filter(|d| d.len() >= 3).and_then(|d| d.parse::<usize>().ok());
            index.is_some_and(|i| i >= variants.len()) && e.path().join("run.json").is_file()
        })
        .map(|e| e.path())
        .collect();
    found.sort();
    found
}

/// The refusal for a sweep directory that holds other results: one line per variant.
pub fn refusal(out: &Path, differing: &[(String, String)], strays: &[PathBuf], count: usize) -> String {
    let mut text = format!("the sweep directory `{}` holds results of another sweep; nothing was run\n", out.display());
    for (dir, why) in differing {
        text.push_str(&format!("  {dir}: {why}\n"));
    }
    for s in strays {
        let name = s.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        text.push_str(&format!("  {name}: not a variant of this sweep (it has {count})\n"));
    }
    text.push_str(
        "  = help: pass another --out for a new sweep, or --overwrite to replace these variants (their run \
         directories are deleted and run again)",
    );
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_dir(root: &Path, graph: &str, only: &[&str]) -> PathBuf {
        let dir = root.join("v000");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("graph.yaml"), graph).unwrap();
        let record = serde_json::json!({"status": "succeeded", "only": only});
        std::fs::write(dir.join("run.json"), record.to_string()).unwrap();
        dir
    }

    #[test]
    fn only_the_same_resolved_graph_and_only_list_is_the_same_variant() {
        let tmp = tempfile::tempdir().unwrap();
        assert_eq!(state(&tmp.path().join("v000"), "a: 1\n", &[]), Existing::Fresh);
        let dir = run_dir(tmp.path(), "a: 1\nsize: [32, 24]\n", &[]);
        assert_eq!(state(&dir, "a: 1\nsize: [32, 24]\n", &[]), Existing::Same("succeeded".into()));
        let Existing::Differs(why) = state(&dir, "a: 1\nsize: [16, 12]\n", &[]) else { panic!() };
        assert_eq!(why, "its graph.yaml differs at line 2: was `size: [32, 24]`, now `size: [16, 12]`");
        let Existing::Differs(why) = state(&dir, "a: 1\n", &[]) else { panic!() };
        assert!(why.contains("line 2: was `size: [32, 24]`, now (end of file)"), "{why}");
        let Existing::Differs(why) = state(&dir, "a: 1\nsize: [32, 24]\n", &["eval".into()]) else { panic!() };
        assert_eq!(why, "it ran with --only [], now [eval]");
    }

    #[test]
    fn strays_are_variant_folders_past_the_sweep_with_a_run() {
        let tmp = tempfile::tempdir().unwrap();
        for d in ["v000", "v001", "v002", "vx", "notes"] {
            std::fs::create_dir_all(tmp.path().join(d)).unwrap();
            std::fs::write(tmp.path().join(d).join("run.json"), "{}").unwrap();
        }
        std::fs::create_dir_all(tmp.path().join("v003")).unwrap();
        let one = vec![Variant { index: 0, overrides: vec![], values: vec![] }];
        let found = strays(tmp.path(), &one);
        assert_eq!(found, vec![tmp.path().join("v001"), tmp.path().join("v002")]);
        let text = refusal(tmp.path(), &[("v000".into(), "why".into())], &found, 1);
        assert!(text.contains("v000: why") && text.contains("v002: not a variant of this sweep (it has 1)"), "{text}");
        assert!(text.contains("--overwrite"), "{text}");
    }
}
