//! Diagnostics: errors and warnings that point at a place in a graph file
//! (line:column) or at a `--set` override, rendered with a source snippet.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where a YAML value came from: the graph file, or the n-th `--set` override.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Origin {
    /// The graph file itself.
    File,
    /// The `--set` override with this index (0-based, in command-line order).
    Override(usize),
}

/// A position in a graph source: origin plus 1-based line and column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Loc {
    /// Which source the position refers to.
    pub origin: Origin,
    /// 1-based line (0 when unknown).
    pub line: u32,
    /// 1-based column (0 when unknown).
    pub col: u32,
}

impl Loc {
    /// A position in the graph file.
    pub fn file(line: u32, col: u32) -> Self {
        Loc { origin: Origin::File, line, col }
    }

    /// The start of the `index`-th override.
    pub fn override_arg(index: usize) -> Self {
        Loc { origin: Origin::Override(index), line: 1, col: 1 }
    }
}

/// Severity of a diagnostic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// The graph cannot run.
    Error,
    /// The graph runs, but something is probably not what the author meant.
    Warning,
}

/// One problem found in a graph, with its location and an optional hint.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// Where the problem is; `None` for problems of the graph as a whole.
    pub loc: Option<Loc>,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub help: Option<String>,
}

impl Diagnostic {
    /// An error at `loc`.
    pub fn error(loc: impl Into<Option<Loc>>, message: impl Into<String>) -> Self {
        Diagnostic { severity: Severity::Error, loc: loc.into(), message: message.into(), help: None }
    }

    /// A warning at `loc`.
    pub fn warning(loc: impl Into<Option<Loc>>, message: impl Into<String>) -> Self {
        Diagnostic { severity: Severity::Warning, loc: loc.into(), message: message.into(), help: None }
    }

    /// Adds a hint telling the user what to do.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }

    /// Adds a hint only when `help` is `Some`.
    pub fn with_optional_help(mut self, help: Option<String>) -> Self {
        if help.is_some() {
            self.help = help;
        }
        self
    }

    /// True for errors.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// The texts diagnostics point into: the graph file and the overrides.
#[derive(Clone, Debug, Default)]
pub struct Sources {
    /// Path of the graph file as the user gave it.
    pub path: PathBuf,
    /// Full text of the graph file.
    pub text: String,
    /// The `--set KEY=VALUE` arguments, in order.
    pub overrides: Vec<String>,
    /// The flag the overrides came with, for messages (`--set`, or `--sweep`).
    pub flag: &'static str,
    /// Colour the severity, the caret and the help with ANSI codes (for a terminal).
    pub color: bool,
}

/// `text` in ANSI style `code` when `on`.
fn paint(on: bool, code: &str, text: &str) -> String {
    if on {
        format!("\x1b[{code}m{text}\x1b[0m")
    } else {
        text.to_string()
    }
}

impl Sources {
    /// Sources for a graph file's text and its overrides.
    pub fn new(path: impl AsRef<Path>, text: impl Into<String>, overrides: Vec<String>) -> Self {
        Sources { path: path.as_ref().to_path_buf(), text: text.into(), overrides, flag: "--set", color: false }
    }

    /// The same sources, naming their overrides' flag `flag` in messages.
    pub fn with_flag(mut self, flag: &'static str) -> Self {
        self.flag = flag;
        self
    }

    /// The same sources, rendered with ANSI colours when `color` (a terminal that wants them).
    pub fn with_color(mut self, color: bool) -> Self {
        self.color = color;
        self
    }

    /// Renders one diagnostic as `file:line:col: error: message`, a snippet and a hint.
    pub fn render(&self, d: &Diagnostic) -> String {
        let mut out = String::new();
        let (kind, code) = match d.severity {
            Severity::Error => ("error", "1;31"),
            Severity::Warning => ("warning", "1;33"),
        };
        let kind = paint(self.color, code, kind);
        match d.loc {
            Some(Loc { origin: Origin::File, line, col }) if line > 0 => {
                out.push_str(&format!("{}:{}:{}: {kind}: {}\n", self.path.display(), line, col, d.message));
                if let Some(text) = self.text.lines().nth(line as usize - 1) {
                    let gutter = line.to_string();
                    let pad = " ".repeat(gutter.len());
                    let caret_pad: String = text
                        .chars()
                        .take(col.saturating_sub(1) as usize)
                        .map(|c| if c == '\t' { '\t' } else { ' ' })
                        .collect();
                    let caret = paint(self.color, code, "^");
                    out.push_str(&format!("{pad} |\n{gutter} | {text}\n{pad} | {caret_pad}{caret}\n"));
                }
            }
            Some(Loc { origin: Origin::Override(i), .. }) => {
                let arg = self.overrides.get(i).map(String::as_str).unwrap_or("?");
                out.push_str(&format!("{} {arg}: {kind}: {}\n", self.flag, d.message));
            }
            _ => out.push_str(&format!("{}: {kind}: {}\n", self.path.display(), d.message)),
        }
        if let Some(help) = &d.help {
            out.push_str(&format!("  {} {help}\n", paint(self.color, "1;36", "= help:")));
        }
        out
    }

    /// Renders all diagnostics, errors first then warnings, each group in source order.
    pub fn render_all(&self, diags: &Diagnostics) -> String {
        let mut sorted: Vec<&Diagnostic> = diags.0.iter().collect();
        sorted.sort_by_key(|d| (d.severity, d.loc));
        let mut out: String = sorted.iter().map(|d| self.render(d)).collect();
        let errors = diags.error_count();
        let warnings = diags.0.len() - errors;
        if errors > 0 {
            out.push_str(&format!(
                "{}: {errors} error{}, {warnings} warning{}\n",
                self.path.display(),
                plural(errors),
                plural(warnings)
            ));
        }
        out
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// A list of diagnostics collected over a whole pass (everything is reported together).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    /// Appends one diagnostic.
    pub fn push(&mut self, d: Diagnostic) {
        self.0.push(d);
    }

    /// Number of errors (warnings not counted).
    pub fn error_count(&self) -> usize {
        self.0.iter().filter(|d| d.is_error()).count()
    }

    /// True when at least one error was found.
    pub fn has_errors(&self) -> bool {
        self.error_count() > 0
    }

    /// Iterates over the warnings only.
    pub fn warnings(&self) -> impl Iterator<Item = &Diagnostic> {
        self.0.iter().filter(|d| !d.is_error())
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            match d.loc {
                Some(l) => writeln!(f, "{:?} {}:{}: {}", l.origin, l.line, l.col, d.message)?,
                None => writeln!(f, "{}", d.message)?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_location_snippet_and_help() {
        let src = Sources::new("g.yaml", "version: 1\nnodes:\n  a: {op: sorce.images}\n", vec![]);
        let d = Diagnostic::error(Loc::file(3, 10), "unknown operator `sorce.images`")
            .with_help("did you mean `source.images`?");
        let text = src.render(&d);
        assert!(text.starts_with("g.yaml:3:10: error: unknown operator `sorce.images`\n"), "{text}");
        assert!(text.contains("3 |   a: {op: sorce.images}"), "{text}");
        assert!(text.contains("  |          ^"), "{text}");
        assert!(text.contains("= help: did you mean `source.images`?"), "{text}");
    }

    #[test]
    fn renders_override_origin() {
        let src = Sources::new("g.yaml", "", vec!["flow.params.x=1".into()]);
        let d = Diagnostic::error(Loc::override_arg(0), "bad");
        assert_eq!(src.render(&d), "--set flow.params.x=1: error: bad\n");
    }

    #[test]
    fn colour_is_only_on_the_severity_the_caret_and_the_help() {
        let src = Sources::new("g.yaml", "a: 1\n", vec![]).with_color(true);
        let d = Diagnostic::warning(Loc::file(1, 1), "odd").with_help("fix it");
        let text = src.render(&d);
        assert!(text.starts_with("g.yaml:1:1: \x1b[1;33mwarning\x1b[0m: odd\n"), "{text:?}");
        assert!(text.contains("\x1b[1;36m= help:\x1b[0m fix it"), "{text:?}");
        assert!(!Sources::new("g.yaml", "a: 1\n", vec![]).render(&d).contains('\x1b'));
    }
}
