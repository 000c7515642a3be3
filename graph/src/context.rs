//! What a running node can see: its seed, its artifact folder, cancellation, progress
//! bars, and the item-parallel helper that operators use to map over frames or pairs.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use crate::error::OpError;
use crate::seed;

/// Progress bars of a run; hidden when progress display is off or stderr is not a terminal.
#[derive(Clone)]
pub struct ProgressHub {
    multi: MultiProgress,
}

impl ProgressHub {
    /// Bars drawn on stderr when `visible`, otherwise hidden.
    pub fn new(visible: bool) -> Self {
        let target = if visible { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
        ProgressHub { multi: MultiProgress::with_draw_target(target) }
    }

    /// A hub that draws nothing (tests, benchmarks).
    pub fn hidden() -> Self {
        Self::new(false)
    }

    /// The underlying indicatif handle (log output suspends bars through it).
    pub fn multi(&self) -> &MultiProgress {
        &self.multi
    }

    /// A new bar of `len` steps labelled `label`.
    pub fn bar(&self, len: u64, label: &str) -> ProgressBar {
        let bar = self.multi.add(ProgressBar::new(len));
        let style = ProgressStyle::with_template("{prefix:>16} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        bar
    }
}

/// The environment of one node while it runs.
pub struct NodeContext<'a> {
    /// The node id.
    pub node_id: &'a str,
    seed: u64,
    seed_read: AtomicBool,
    graph_dir: &'a Path,
    artifact_dir: PathBuf,
    cancel: &'a AtomicBool,
    progress: &'a ProgressHub,
    wanted: Vec<String>,
    resuming: bool,
}

impl<'a> NodeContext<'a> {
    /// A context; `artifact_dir` is created on first use.
    pub fn new(
        node_id: &'a str,
        seed: u64,
        graph_dir: &'a Path,
        artifact_dir: PathBuf,
        cancel: &'a AtomicBool,
        progress: &'a ProgressHub,
    ) -> Self {
        NodeContext {
            node_id,
            seed,
            seed_read: AtomicBool::new(false),
            graph_dir,
            artifact_dir,
            cancel,
            progress,
            wanted: Vec::new(),
            resuming: false,
        }
    }

    /// Declares which outputs some downstream node consumes (the scheduler calls this).
    pub fn with_wanted_outputs(mut self, wanted: Vec<String>) -> Self {
        self.wanted = wanted;
        self
    }

    /// Marks this run as the continuation of an interrupted one (the scheduler calls this).
    pub fn with_resume(mut self, resuming: bool) -> Self {
        self.resuming = resuming;
        self
    }

    /// True when this run continues an interrupted run in the same run directory: the
    /// artifact folder may hold state the node saved before (a node that saves none simply
    /// recomputes). A resumed node must give the same results as an uninterrupted run.
    pub fn resuming(&self) -> bool {
        self.resuming
    }

    /// True when output `name` is wired to a consumer. An operator may skip computing an
    /// output nobody consumes; it must produce every wanted one.
    pub fn output_wanted(&self, name: &str) -> bool {
        self.wanted.iter().any(|w| w == name)
    }

    /// The node's own folder in the run directory, not created (for a node that writes
    /// there only sometimes; [`NodeContext::artifact_dir`] creates it).
    pub fn artifact_path(&self) -> &Path {
        &self.artifact_dir
    }

    /// The node's own folder in the run directory, created if needed.
    pub fn artifact_dir(&self) -> Result<&Path, OpError> {
        std::fs::create_dir_all(&self.artifact_dir).map_err(|e| OpError::io("create", &self.artifact_dir, e))?;
        Ok(&self.artifact_dir)
    }

    /// The run directory itself (the node's folder is `nodes/<id>` inside it). Only
    /// operators that publish run-level results (tables, reports) write here, and only the
    /// files their docs name.
    pub fn run_dir(&self) -> Result<&Path, OpError> {
        let dir = self.artifact_dir.parent().and_then(Path::parent).unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).map_err(|e| OpError::io("create", dir, e))?;
        Ok(dir)
    }

    /// Resolves a path from the graph file: relative paths are relative to the graph's folder.
    pub fn resolve_path(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.graph_dir.join(p)
        }
    }

    /// The node's seed (derived from the graph seed and the id, or the node's own `seed:`).
    /// Only an operator whose bound form says it uses its seed
    /// ([`crate::BoundOperator::uses_seed`]) may read it: the node cache leaves the seed out
    /// of the other nodes' keys, and the scheduler refuses the outputs of a node that reads
    /// a seed it said it does not use.
    pub fn seed(&self) -> u64 {
        self.seed_read.store(true, Ordering::Relaxed);
        self.seed
    }

    /// The seed for item `index` of this node (reads [`NodeContext::seed`]).
    pub fn item_seed(&self, index: usize) -> u64 {
        seed::item_seed(self.seed(), index as u64)
    }

    /// True once [`NodeContext::seed`] (or [`NodeContext::item_seed`]) has been read.
    pub fn seed_read(&self) -> bool {
        self.seed_read.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once another node has failed; long loops should call this.
    pub fn check_cancelled(&self) -> Result<(), OpError> {
        if self.cancel.load(Ordering::Relaxed) {
            Err(OpError::Cancelled)
        } else {
            Ok(())
        }
    }

    /// A progress bar for this node (hidden when progress is off).
    pub fn progress(&self, len: usize, what: &str) -> ProgressBar {
        let bar = self.progress.bar(len as u64, self.node_id);
        bar.set_message(what.to_string());
        bar
    }

    /// Maps `f` over `items` in parallel on the run's thread pool, with a progress bar.
    ///
    /// Results keep the order of `items`; when several items fail, the error of the
    /// first failing item (lowest index) is returned, so failures are deterministic too.
    pub fn map_items<T, R, F>(&self, items: &[T], what: &str, f: F) -> Result<Vec<R>, OpError>
    where
        T: Sync,
        R: Send,
        F: Fn(usize, &T) -> Result<R, OpError> + Sync + Send,
    {
        let bar = self.progress(items.len(), what);
        let results: Vec<Result<R, OpError>> = items
            .par_iter()
            .enumerate()
            .map(|(i, item)| {
                self.check_cancelled()?;
                let r = f(i, item);
                bar.inc(1);
                r
            })
            .collect();
        bar.finish_and_clear();
        self.progress.multi().remove(&bar);
        results.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_items_keeps_order_and_reports_first_error() {
        let cancel = AtomicBool::new(false);
        let hub = ProgressHub::hidden();
        let dir = PathBuf::from(".");
        let ctx = NodeContext::new("n", 1, &dir, dir.join("x"), &cancel, &hub);
        let items: Vec<usize> = (0..100).collect();
        let out = ctx.map_items(&items, "sq", |_, x| Ok(x * x)).unwrap();
        assert_eq!(out[9], 81);
        let err = ctx
            .map_items(
                &items,
                "fail",
                |i, _| {
                    if i % 10 == 7 {
                        Err(OpError::failed(format!("item {i}")))
                    } else {
                        Ok(i)
                    }
                },
            )
            .unwrap_err();
        assert_eq!(err.to_string(), "item 7");
        cancel.store(true, Ordering::Relaxed);
        assert!(matches!(ctx.map_items(&items, "c", |_, x| Ok(*x)), Err(OpError::Cancelled)));
    }
}
