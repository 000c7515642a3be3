//! `descry cache ls|gc`, and opening the node cache for `run` and `sweep`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::SystemTime;

use descry_graph::cache::plan::recomputed;
use descry_graph::cache::{Cache, GcPolicy};
use descry_graph::Registry;

use crate::cli::{CacheArgs, CacheCommand};

/// The cache a run uses, or `None` with `--no-cache` (or `DESCRY_NO_CACHE=1` in the
/// environment, which the end-to-end tests set so they never share a cache). With a remote
/// tier (`--cache-remote`, `DESCRY_CACHE_REMOTE`) it is opened and checked here, before
/// anything runs: an unreachable endpoint, refused credentials, a missing bucket or a
/// prefix of an incompatible descry are errors.
pub fn open(registry: &Registry, args: &CacheArgs) -> anyhow::Result<Option<Arc<Cache>>> {
    if !enabled(args) {
        return Ok(None);
    }
    let tiers = Tiers { dir: args.cache_dir.clone(), remote: args.remote() };
    Ok(Some(Arc::new(tiers.open(registry)?)))
}

/// The local folder of the cache [`open`] gives, without its remote tier: for a dry run,
/// which reports what the folder holds and must not download entries into it.
pub fn open_local(registry: &Registry, args: &CacheArgs) -> Option<Arc<Cache>> {
    let tiers = Tiers { dir: args.cache_dir.clone(), remote: None };
    enabled(args).then(|| Arc::new(tiers.local(registry)))
}

/// Whether the cache is on: not `--no-cache`, nor `DESCRY_NO_CACHE=1`.
fn enabled(args: &CacheArgs) -> bool {
    let off_by_env = std::env::var("DESCRY_NO_CACHE").is_ok_and(|v| !v.is_empty() && v != "0");
    !args.no_cache && !off_by_env
}

/// Where the cache lives: its folder and, optionally, its remote tier's URL.
pub struct Tiers {
    /// The local folder (default [`Cache::default_root`]).
    pub dir: Option<PathBuf>,
    /// `s3://bucket/prefix`, if any.
    pub remote: Option<String>,
}

impl Tiers {
    /// The local folder alone.
    fn local(&self, registry: &Registry) -> Cache {
        Cache::new(root(self.dir.clone()), registry.codecs().clone())
    }

    /// The cache, with its remote tier opened and checked.
    fn open(&self, registry: &Registry) -> anyhow::Result<Cache> {
        let cache = self.local(registry);
        match &self.remote {
            Some(url) => {
                let tier = descry_s3::S3Tier::open(url, registry.codecs()).map_err(anyhow::Error::msg)?;
                Ok(cache.with_remote(Arc::new(tier)))
            }
            None => Ok(cache),
        }
    }
}

/// Uploads the local entries the remote lacks (`descry cache push`).
fn push(cache: &Cache) -> anyhow::Result<()> {
    let Some(remote) = cache.remote() else {
        anyhow::bail!("`descry cache push` needs --cache-remote s3://BUCKET/PREFIX (or DESCRY_CACHE_REMOTE)")
    };
    let entries: Vec<_> = cache.list()?.into_iter().filter(|e| e.meta.format != 0).collect();
    let (mut pushed, mut objects) = (0, 0);
    for e in &entries {
        let new = cache.push(e)?;
        if new > 0 {
            pushed += 1;
            objects += new;
        }
    }
    println!(
        "cache {} → {}: {pushed} of {} entries uploaded ({objects} objects), the rest were there",
        cache.root().display(),
        remote.location(),
        entries.len()
    );
    Ok(())
}

/// Downloads the remote's entries the local folder lacks (`descry cache pull`).
fn pull(cache: &Cache) -> anyhow::Result<()> {
    let Some(remote) = cache.remote() else {
        anyhow::bail!("`descry cache pull` needs --cache-remote s3://BUCKET/PREFIX (or DESCRY_CACHE_REMOTE)")
    };
    let keys = remote.keys().map_err(|e| anyhow::anyhow!("cannot list the remote cache {}: {e}", remote.location()))?;
    let (mut pulled, mut corrupt) = (0, 0);
    for hex in &keys {
        let Some(key) = descry_graph::cache::CacheKey::parse(hex) else { continue };
        if cache.lookup_local(&key).is_some() {
            continue;
        }
        match cache.pull(&key)? {
            descry_graph::cache::Pulled::Entry(_) => pulled += 1,
            descry_graph::cache::Pulled::Corrupt(why) => {
                eprintln!("warning: remote entry {hex} is corrupt ({why}); deleted there");
                corrupt += 1;
            }
            descry_graph::cache::Pulled::Absent => {}
        }
    }
    println!(
        "cache {} ← {}: {pulled} of {} entries downloaded, {corrupt} corrupt (deleted there), the rest were here",
        cache.root().display(),
        remote.location(),
        keys.len()
    );
    Ok(())
}

/// Operators of `registry` whose entries no run reads: recomputed ones (an older descry may
/// have stored them).
fn unread_ops(registry: &Registry) -> Vec<String> {
    registry.iter().filter(|op| recomputed(op.as_ref())).map(|op| op.spec().name.clone()).collect()
}

/// The default size limit of the node cache: 20 GiB.
const DEFAULT_LIMIT: u64 = 20 << 30;

/// The cache's size limit: `DESCRY_CACHE_MAX_SIZE` (e.g. `50G`, `none`), else 20 GiB; with
/// the words that say where it comes from.
fn limit() -> (Option<u64>, &'static str) {
    match std::env::var("DESCRY_CACHE_MAX_SIZE") {
        Ok(v) if !v.is_empty() => match crate::cli::parse_bytes(&v) {
            Ok(l) => (l.0, "DESCRY_CACHE_MAX_SIZE"),
            Err(e) => {
                tracing::warn!("DESCRY_CACHE_MAX_SIZE: {e}; using 20G");
                (Some(DEFAULT_LIMIT), "the default; DESCRY_CACHE_MAX_SIZE is not a size")
            }
        },
        _ => (Some(DEFAULT_LIMIT), "the default; DESCRY_CACHE_MAX_SIZE sets another"),
    }
}

/// Keeps the cache within its size limit ([`limit`]) after a run: entries no run reads
/// first, then the least recently used.
pub fn trim(registry: &Registry, cache: &Cache) {
    let (limit, _) = limit();
    let Some(max_bytes) = limit else { return };
    match cache.gc(&GcPolicy { max_bytes: Some(max_bytes), unread_ops: unread_ops(registry), ..Default::default() }) {
        Ok(r) if r.removed > 0 => {
            tracing::info!(removed = r.removed, freed = %size(r.freed), "cache trimmed to {}", size(max_bytes))
        }
        Ok(_) => {}
        Err(e) => tracing::warn!("cannot trim the cache: {e}"),
    }
}

fn root(dir: Option<PathBuf>) -> PathBuf {
    dir.unwrap_or_else(Cache::default_root)
}

/// Human size: `1.5 MiB`.
pub fn size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

fn age(t: SystemTime) -> String {
    let s = SystemTime::now().duration_since(t).map(|d| d.as_secs()).unwrap_or(0);
    match s {
        0..=119 => format!("{s}s"),
        120..=7199 => format!("{}m", s / 60),
        7200..=172_799 => format!("{}h", s / 3600),
        _ => format!("{}d", s / 86400),
    }
}

/// Runs `descry cache …`.
pub fn cache(registry: &Registry, command: CacheCommand, tiers: Tiers) -> anyhow::Result<ExitCode> {
    // Only push and pull reach the remote tier; the other commands work on the folder alone.
    let remote = match command {
        CacheCommand::Push | CacheCommand::Pull => crate::cli::remote_or_env(tiers.remote),
        _ => None,
    };
    let cache = Tiers { remote, ..tiers }.open(registry)?;
    let unread = unread_ops(registry);
    match command {
        CacheCommand::Ls => {
            let entries = cache.list()?;
            let (max, from) = limit();
            let max = max.map_or_else(|| "no size limit".to_string(), |m| format!("limit {}", size(m)));
            println!(
                "cache {}: {} entries, {} ({max}, {from}; runs trim to it)",
                cache.root().display(),
                entries.len(),
                size(entries.iter().map(|e| e.bytes()).sum())
            );
            if entries.is_empty() {
                return Ok(ExitCode::SUCCESS);
            }
            let op_w = entries.iter().map(|e| e.meta.op.len()).max().unwrap_or(2).max(2);
            println!(
                "{:12}  {:op_w$}  {:>10}  {:>6}  {:>9}  node (graph), outputs",
                "key", "op", "size", "used", "saves"
            );
            for e in &entries {
                let m = &e.meta;
                let outputs: Vec<&str> = m.outputs.keys().map(String::as_str).collect();
                let what = if m.format == 0 {
                    "unreadable entry (gc removes it)".to_string()
                } else if unread.contains(&m.op) {
                    format!("{} ({}): no run reads it, the operator is recomputed now (gc removes it)", m.node, m.graph)
                } else {
                    format!("{} ({}), {}", m.node, m.graph, outputs.join(", "))
                };
                println!(
                    "{:12}  {:op_w$}  {:>10}  {:>6}  {:>9}  {what}",
                    &m.key[..12],
                    m.op,
                    size(e.bytes()),
                    age(e.last_used()),
                    format!("{:.1} s", m.compute_ms / 1e3),
                );
            }
        }
        CacheCommand::Gc { older_than, max_size, all } => {
            let policy = GcPolicy { older_than: older_than.0, max_bytes: max_size.0, all, unread_ops: unread };
            let report = cache.gc(&policy)?;
            println!(
                "cache {}: removed {} entries ({}), kept {} ({})",
                cache.root().display(),
                report.removed,
                size(report.freed),
                report.kept,
                size(report.kept_bytes)
            );
        }
        CacheCommand::Push => push(&cache)?,
        CacheCommand::Pull => pull(&cache)?,
    }
    Ok(ExitCode::SUCCESS)
}
