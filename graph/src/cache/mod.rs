//! The node cache: outputs of deterministic nodes stored by content-addressed key, so
//! unchanged upstream work (decoded video, masks, flow, SIFT) is reused across runs and
//! across the variants of a sweep.
//!
//! Layout under the cache root:
//! `entries/<k[0..2]>/<key>/entry.json` (operator, params, one record per output port with
//! its type, codec version, size and SHA-256), `<port>.bin` per output, and `artifacts/`
//! (copies of the files of the node's folder in the run directory, restored as copies on a
//! hit: a run directory and the cache never share a file, so an edit in one cannot change
//! the other; reflinked where the file system can). An entry is
//! built in `tmp/` and renamed into place, so readers see whole entries or none. A hit is
//! verified against its checksums before use; a corrupt entry is removed and recomputed.
//! The modification time of `entry.json` records the last use (for `gc`).
//!
//! Which nodes are cached: those whose operator is cacheable ([`crate::Operator::cacheable`]),
//! not recomputed ([`crate::Operator::recomputed`]: keyed, never stored, see [`plan`]), and
//! all of whose output types have a [`ValueCodec`]. Keys come from [`key`].

pub mod key;
pub mod plan;
pub mod remote;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

pub use crate::codec::{ByteReader, ByteWriter, CodecError, Codecs, ValueCodec};
pub use key::CacheKey;
pub use plan::{CachePlan, NodeAction};
pub use remote::{Pulled, RemoteTier};

use crate::value::Value;

/// Why the cache could not do something.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// A file-system error.
    #[error("cache: cannot {action} `{}`: {source}", path.display())]
    Io {
        /// What was attempted.
        action: &'static str,
        /// On which path.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An entry is damaged (checksum, size, or format).
    #[error("cache entry `{}` is corrupt: {reason}", dir.display())]
    Corrupt {
        /// The entry's folder.
        dir: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A value could not be encoded.
    #[error("cache: cannot encode a `{ty}` value: {reason}")]
    Encode {
        /// Port type.
        ty: String,
        /// Why.
        reason: String,
    },
    /// A value has no codec (the node is not cacheable).
    #[error("no cache codec for port type `{0}`")]
    NoCodec(String),
    /// The remote tier failed.
    #[error("cache: cannot {action} the remote cache {location}: {reason}")]
    Remote {
        /// What was attempted.
        action: &'static str,
        /// The remote's location.
        location: String,
        /// Why it failed.
        reason: String,
    },
}

fn io<'a>(action: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> CacheError + 'a {
    move |source| CacheError::Io { action, path: path.to_path_buf(), source }
}

/// One stored output of an entry.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StoredOutput {
    /// Port type name.
    #[serde(rename = "type")]
    pub ty: String,
    /// Version of the codec that wrote it.
    pub codec_version: u32,
    /// File name inside the entry.
    pub file: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the file.
    pub sha256: String,
    /// The value's one-line summary (reported when the value is not loaded).
    pub summary: String,
}

/// One file of an entry's `artifacts/` folder.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StoredArtifact {
    /// Path relative to `artifacts/`.
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the file.
    pub sha256: String,
}

/// What `entry.json` records.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EntryMeta {
    /// Entry format ([`key::FORMAT`]).
    pub format: u32,
    /// The key, hex.
    pub key: String,
    /// Operator name.
    pub op: String,
    /// Operator version.
    pub op_version: u32,
    /// Id of the node that produced it (first writer).
    pub node: String,
    /// Graph the node was in.
    pub graph: String,
    /// Params with defaults.
    pub params: serde_json::Value,
    /// Seconds since the Unix epoch when stored.
    pub created_unix: u64,
    /// How long the node took to compute, ms (what a hit saves).
    pub compute_ms: f64,
    /// Outputs by port name.
    pub outputs: BTreeMap<String, StoredOutput>,
    /// Files of the node's artifact folder.
    pub artifacts: Vec<StoredArtifact>,
}

/// An entry found on disk.
#[derive(Clone, Debug)]
pub struct Entry {
    /// Its folder.
    pub dir: PathBuf,
    /// What `entry.json` says.
    pub meta: EntryMeta,
}

impl Entry {
    /// Total bytes of outputs and artifacts.
    pub fn bytes(&self) -> u64 {
        self.meta.outputs.values().map(|o| o.bytes).sum::<u64>()
            + self.meta.artifacts.iter().map(|a| a.bytes).sum::<u64>()
    }

    /// When it was last used (stored or hit).
    pub fn last_used(&self) -> SystemTime {
        std::fs::metadata(self.dir.join("entry.json")).and_then(|m| m.modified()).unwrap_or(UNIX_EPOCH)
    }
}

/// What a node produced, for [`Cache::store`].
pub struct NodeOutputs<'a> {
    /// Operator name and version.
    pub op: (&'a str, u32),
    /// Node id and graph name.
    pub node: (&'a str, &'a str),
    /// Params with defaults.
    pub params: serde_json::Value,
    /// Compute time, ms.
    pub compute_ms: f64,
    /// Produced outputs by port name.
    pub values: Vec<(&'a str, &'a Value)>,
    /// The node's artifact folder in the run directory (copied when it exists).
    pub artifacts: &'a Path,
    /// Top-level names in the artifact folder not to copy.
    pub excludes: &'a [&'static str],
}

/// What `gc` should remove.
#[derive(Clone, Debug, Default)]
pub struct GcPolicy {
    /// Remove entries not used for longer than this.
    pub older_than: Option<Duration>,
    /// Then remove the least recently used entries until the cache is at most this big.
    pub max_bytes: Option<u64>,
    /// Remove everything.
    pub all: bool,
    /// Operators whose entries no run reads any more (those recomputed now, see
    /// [`crate::Operator::recomputed`]; entries an older descry stored): removed first.
    pub unread_ops: Vec<String>,
}

/// What `gc` did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GcReport {
    /// Entries removed.
    pub removed: usize,
    /// Bytes freed.
    pub freed: u64,
    /// Entries kept.
    pub kept: usize,
    /// Bytes kept.
    pub kept_bytes: u64,
}

/// The cache at one root folder, with the codecs of the registered value types, and
/// optionally a remote tier behind it ([`remote`]).
pub struct Cache {
    root: PathBuf,
    codecs: Codecs,
    remote: Option<Arc<dyn RemoteTier>>,
}

impl Cache {
    /// A cache rooted at `root` (created on first store).
    pub fn new(root: impl Into<PathBuf>, codecs: Codecs) -> Self {
        Cache { root: root.into(), codecs, remote: None }
    }

    /// The default root: `$DESCRY_CACHE_DIR`, else `$XDG_CACHE_HOME/descry/nodes`, else
    /// `$HOME/.cache/descry/nodes`, else `.descry-cache` in the working folder.
    pub fn default_root() -> PathBuf {
        let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
        if let Some(dir) = env("DESCRY_CACHE_DIR") {
            return dir;
        }
        if let Some(dir) = env("XDG_CACHE_HOME") {
            return dir.join("descry").join("nodes");
        }
        match env("HOME") {
            Some(home) => home.join(".cache").join("descry").join("nodes"),
            None => PathBuf::from(".descry-cache"),
        }
    }

    /// The root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The codec for port type `name`.
    pub fn codec(&self, name: &str) -> Option<&Arc<dyn ValueCodec>> {
        self.codecs.get(name)
    }

    fn entry_dir(&self, key: &CacheKey) -> PathBuf {
        let hex = key.hex();
        self.root.join("entries").join(&hex[..2]).join(hex)
    }

    fn tmp_dir(&self) -> PathBuf {
        self.root.join("tmp")
    }

    /// The entry for `key`, if one is stored (not verified; see [`Cache::verify`]): in the
    /// local folder, else downloaded from the remote tier into it.
    pub fn lookup(&self, key: &CacheKey) -> Option<Entry> {
        self.lookup_local(key).or_else(|| self.lookup_remote(key))
    }

    /// The entry for `key` in the local folder only.
    pub fn lookup_local(&self, key: &CacheKey) -> Option<Entry> {
        let dir = self.entry_dir(key);
        let text = std::fs::read_to_string(dir.join("entry.json")).ok()?;
        let meta: EntryMeta = serde_json::from_str(&text).ok()?;
        (meta.format == key::FORMAT && meta.key == key.hex()).then_some(Entry { dir, meta })
    }

    /// Checks that `entry` holds `ports` in the current codec versions and that those
    /// outputs and every artifact match their checksums.
    pub fn verify(&self, entry: &Entry, ports: &[&str]) -> Result<(), CacheError> {
        let corrupt = |reason: String| CacheError::Corrupt { dir: entry.dir.clone(), reason };
        for port in ports {
            let out = entry.meta.outputs.get(*port).ok_or_else(|| corrupt(format!("output `{port}` missing")))?;
            self.check_codec(out).map_err(corrupt)?;
            check_file(&entry.dir.join(&out.file), out.bytes, &out.sha256).map_err(corrupt)?;
        }
        for a in &entry.meta.artifacts {
            check_file(&artifact_path(entry, a)?, a.bytes, &a.sha256).map_err(corrupt)?;
        }
        Ok(())
    }

    fn check_codec(&self, out: &StoredOutput) -> Result<(), String> {
        match self.codecs.get(out.ty.as_str()) {
            Some(c) if c.version() == out.codec_version => Ok(()),
            Some(c) => {
                Err(format!("written by {} codec v{}, this build has v{}", out.ty, out.codec_version, c.version()))
            }
            None => Err(format!("no codec for `{}` in this build", out.ty)),
        }
    }

    /// True when `entry` holds every port in `ports` in the current codec versions.
    pub fn covers(&self, entry: &Entry, ports: &[&str]) -> bool {
        ports.iter().all(|p| entry.meta.outputs.get(*p).is_some_and(|o| self.check_codec(o).is_ok()))
    }

    /// Reads output `port` of `entry`, decoding it as it is read from the file (so the
    /// file's bytes are never held beside the value) and verifying its checksum again: a
    /// value whose bytes do not match is dropped, whatever it decoded to.
    pub fn load(&self, entry: &Entry, port: &str) -> Result<Value, CacheError> {
        let corrupt = |reason: String| CacheError::Corrupt { dir: entry.dir.clone(), reason };
        let out = entry.meta.outputs.get(port).ok_or_else(|| corrupt(format!("output `{port}` missing")))?;
        let codec = self.codecs.get(out.ty.as_str()).ok_or_else(|| CacheError::NoCodec(out.ty.clone()))?;
        let path = entry.dir.join(&out.file);
        let file = std::fs::File::open(&path).map_err(io("read", &path))?;
        let mut r = ByteReader::from_file(file).map_err(io("read", &path))?;
        let decoded = codec.decode(&mut r);
        // The rest of the file is hashed too, so a damaged file is named as such even when
        // the damage made the decoder stop early.
        let (hash, left) = r.drain_hash().map_err(|e| corrupt(format!("`{}`: {e}", out.file)))?;
        if key::hex(&hash) != out.sha256 {
            return Err(corrupt(format!("`{}` does not match its checksum", out.file)));
        }
        let value = decoded.map_err(|e| corrupt(format!("`{}`: {e}", out.file)))?;
        if left != 0 {
            return Err(corrupt(format!("`{}`: {left} bytes left over after the value", out.file)));
        }
        Ok(value)
    }

    /// Copies the entry's artifacts into `dest` (the node's folder of a new run).
    pub fn restore_artifacts(&self, entry: &Entry, dest: &Path) -> Result<(), CacheError> {
        for a in &entry.meta.artifacts {
            artifact_path(entry, a)?;
            let to = dest.join(&a.path);
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(io("create", parent))?;
            }
            copy_file(&artifact_path(entry, a)?, &to)?;
        }
        Ok(())
    }

    /// Marks `entry` as used now (for `gc`).
    pub fn touch(&self, entry: &Entry) {
        let path = entry.dir.join("entry.json");
        if let Ok(f) = std::fs::File::options().append(true).open(&path) {
            let _ = f.set_modified(SystemTime::now());
        }
    }

    /// Removes an entry (a corrupt one, or for `gc`).
    pub fn remove(&self, entry: &Entry) -> Result<(), CacheError> {
        let tmp = self.tmp_dir();
        std::fs::create_dir_all(&tmp).map_err(io("create", &tmp))?;
        let trash = tmp.join(format!("trash-{}", unique_suffix()));
        // Rename first, so no reader ever sees half an entry.
        std::fs::rename(&entry.dir, &trash).map_err(io("remove", &entry.dir))?;
        std::fs::remove_dir_all(&trash).map_err(io("remove", &trash))
    }

    /// Stores a node's outputs under `key`, atomically; returns the bytes written. An
    /// entry already there is replaced (it lacked outputs this run needed).
    pub fn store(&self, key: &CacheKey, node: &NodeOutputs<'_>) -> Result<u64, CacheError> {
        let tmp_root = self.tmp_dir();
        std::fs::create_dir_all(&tmp_root).map_err(io("create", &tmp_root))?;
        let tmp = tmp_root.join(format!("{}-{}", &key.hex()[..16], unique_suffix()));
        let result = self.write_entry(&tmp, key, node);
        let (written, meta) = match result {
            Ok(done) => done,
            Err(e) => {
                let _ = std::fs::remove_dir_all(&tmp);
                return Err(e);
            }
        };
        let dir = self.entry_dir(key);
        if let Some(parent) = dir.parent() {
            std::fs::create_dir_all(parent).map_err(io("create", parent))?;
        }
        if dir.exists() {
            let old = tmp_root.join(format!("old-{}", unique_suffix()));
            if std::fs::rename(&dir, &old).is_ok() {
                let _ = std::fs::remove_dir_all(&old);
            }
        }
        if let Err(e) = std::fs::rename(&tmp, &dir) {
            let _ = std::fs::remove_dir_all(&tmp);
            // Another process stored the same key at the same moment: theirs is as good.
            if self.lookup_local(key).is_some() {
                return Ok(0);
            }
            return Err(CacheError::Io { action: "rename into", path: dir, source: e });
        }
        self.push_stored(&Entry { dir, meta });
        Ok(written)
    }

    /// Writes the entry's files and `entry.json` into `tmp`; returns the bytes written and
    /// what `entry.json` says.
    fn write_entry(&self, tmp: &Path, key: &CacheKey, node: &NodeOutputs<'_>) -> Result<(u64, EntryMeta), CacheError> {
        std::fs::create_dir_all(tmp).map_err(io("create", tmp))?;
        let mut outputs = BTreeMap::new();
        let mut total = 0u64;
        for (port, value) in &node.values {
            let ty = value.value_type().name;
            let codec = self.codecs.get(ty).ok_or_else(|| CacheError::NoCodec(ty.to_string()))?;
            let file = format!("{port}.bin");
            let path = tmp.join(&file);
            // Encoded straight into the file: a value is never held a second time as bytes.
            let mut w = ByteWriter::to_file(std::fs::File::create(&path).map_err(io("write", &path))?);
            codec.encode(value, &mut w).map_err(|e| CacheError::Encode { ty: ty.to_string(), reason: e.0 })?;
            let (bytes, sha256) = w.finish_file().map_err(io("write", &path))?;
            total += bytes;
            outputs.insert(
                port.to_string(),
                StoredOutput {
                    ty: ty.to_string(),
                    codec_version: codec.version(),
                    file,
                    bytes,
                    sha256: key::hex(&sha256),
                    summary: value.summary(),
                },
            );
        }
        let mut artifacts = Vec::new();
        if node.artifacts.is_dir() {
            copy_tree(node.artifacts, &tmp.join("artifacts"), Path::new(""), node.excludes, &mut artifacts)?;
        }
        total += artifacts.iter().map(|a| a.bytes).sum::<u64>();
        let meta = EntryMeta {
            format: key::FORMAT,
            key: key.hex(),
            op: node.op.0.to_string(),
            op_version: node.op.1,
            node: node.node.0.to_string(),
            graph: node.node.1.to_string(),
            params: node.params.clone(),
            created_unix: SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0),
            compute_ms: node.compute_ms,
            outputs,
            artifacts,
        };
        let text = serde_json::to_string_pretty(&meta).unwrap_or_default();
        let path = tmp.join("entry.json");
        std::fs::write(&path, text).map_err(io("write", &path))?;
        Ok((total, meta))
    }

    /// Every readable entry, newest use first.
    pub fn list(&self) -> Result<Vec<Entry>, CacheError> {
        let root = self.root.join("entries");
        let mut out = Vec::new();
        let shards = match std::fs::read_dir(&root) {
            Ok(r) => r,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
            Err(e) => return Err(CacheError::Io { action: "read", path: root, source: e }),
        };
        for shard in shards.flatten() {
            let Ok(entries) = std::fs::read_dir(shard.path()) else { continue };
            for e in entries.flatten() {
                let Some(key) = e.file_name().to_str().and_then(CacheKey::parse) else { continue };
                match self.lookup_local(&key) {
                    Some(entry) => out.push(entry),
                    // Unreadable entry.json: listed so gc can remove it.
                    None => out.push(Entry { dir: e.path(), meta: broken_meta(&key) }),
                }
            }
        }
        let mut with_time: Vec<(SystemTime, Entry)> = out.into_iter().map(|e| (e.last_used(), e)).collect();
        with_time.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.meta.key.cmp(&b.1.meta.key)));
        Ok(with_time.into_iter().map(|(_, e)| e).collect())
    }

    /// Removes entries by `policy` (and leftovers of interrupted writes in `tmp/`).
    pub fn gc(&self, policy: &GcPolicy) -> Result<GcReport, CacheError> {
        let mut report = GcReport::default();
        let now = SystemTime::now();
        let mut kept = Vec::new();
        for entry in self.list()? {
            let age = now.duration_since(entry.last_used()).unwrap_or_default();
            let broken = entry.meta.format == 0;
            let unread = policy.unread_ops.contains(&entry.meta.op);
            if policy.all || broken || unread || policy.older_than.is_some_and(|max| age > max) {
                report.removed += 1;
                report.freed += entry.bytes();
                self.remove(&entry)?;
            } else {
                kept.push(entry);
            }
        }
        if let Some(max) = policy.max_bytes {
            let mut total: u64 = kept.iter().map(Entry::bytes).sum();
            // `kept` is newest first: drop from the end.
            while total > max {
                let Some(entry) = kept.pop() else { break };
                total -= entry.bytes();
                report.removed += 1;
                report.freed += entry.bytes();
                self.remove(&entry)?;
            }
        }
        report.kept = kept.len();
        report.kept_bytes = kept.iter().map(Entry::bytes).sum();
        let tmp = self.tmp_dir();
        if let Ok(dir) = std::fs::read_dir(&tmp) {
            for e in dir.flatten() {
                let stale = e
                    .metadata()
                    .and_then(|m| m.modified())
                    .is_ok_and(|t| now.duration_since(t).unwrap_or_default() > Duration::from_secs(3600) || policy.all);
                if stale {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        Ok(report)
    }
}

/// Where artifact `a` of `entry` lies; an entry whose artifact path is absolute or climbs
/// out (`..`) is corrupt, so nothing is read or restored outside the entry and the node's
/// folder.
fn artifact_path(entry: &Entry, a: &StoredArtifact) -> Result<PathBuf, CacheError> {
    let rel = Path::new(&a.path);
    let inside = !a.path.is_empty() && rel.components().all(|c| matches!(c, std::path::Component::Normal(_)));
    if !inside {
        return Err(CacheError::Corrupt {
            dir: entry.dir.clone(),
            reason: format!("artifact path `{}` is not inside the entry", a.path),
        });
    }
    Ok(entry.dir.join("artifacts").join(rel))
}

fn broken_meta(key: &CacheKey) -> EntryMeta {
    EntryMeta {
        format: 0,
        key: key.hex(),
        op: "?".into(),
        op_version: 0,
        node: "?".into(),
        graph: "?".into(),
        params: serde_json::Value::Null,
        created_unix: 0,
        compute_ms: 0.0,
        outputs: BTreeMap::new(),
        artifacts: Vec::new(),
    }
}

fn check_file(path: &Path, bytes: u64, sha256: &str) -> Result<(), String> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let len = std::fs::metadata(path).map_err(|e| format!("`{name}`: {e}"))?.len();
    if len != bytes {
        return Err(format!("`{name}` has {len} bytes, recorded {bytes}"));
    }
    let digest = key::file_sha256(path).map_err(|e| format!("`{name}`: {e}"))?;
    if digest != sha256 {
        return Err(format!("`{name}` does not match its checksum"));
    }
    Ok(())
}

fn copy_tree(
    from: &Path,
    to: &Path,
    rel: &Path,
    excludes: &[&str],
    out: &mut Vec<StoredArtifact>,
) -> Result<(), CacheError> {
    let dir = from.join(rel);
    let mut names: Vec<_> =
        std::fs::read_dir(&dir).map_err(io("read", &dir))?.flatten().map(|e| e.file_name()).collect();
    names.sort();
    for name in names {
        if rel.as_os_str().is_empty() && excludes.iter().any(|x| name.to_str() == Some(x)) {
            continue;
        }
        let child = rel.join(&name);
        let src = from.join(&child);
        if src.is_dir() {
            copy_tree(from, to, &child, excludes, out)?;
        } else if src.is_file() {
            let dst = to.join(&child);
            if let Some(parent) = dst.parent() {
                std::fs::create_dir_all(parent).map_err(io("create", parent))?;
            }
            let bytes = copy_file(&src, &dst)?;
            let sha256 = key::file_sha256(&dst).map_err(io("read", &dst))?;
            out.push(StoredArtifact { path: child.to_string_lossy().replace('\\', "/"), bytes, sha256 });
        }
    }
    Ok(())
}

/// Copies `from` to `to` (replacing it) and returns the size: the run directory and the
/// entry never share a file, so an edit in one leaves the other as it was
/// ([`crate::rundir::copy_atomic`]; reflinked where the file system can).
fn copy_file(from: &Path, to: &Path) -> Result<u64, CacheError> {
    crate::rundir::copy_atomic(from, to).map_err(io("copy", from))
}

fn unique_suffix() -> String {
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let thread: String = format!("{:?}", std::thread::current().id()).chars().filter(char::is_ascii_digit).collect();
    format!("{}-{thread}-{nanos}", std::process::id())
}
