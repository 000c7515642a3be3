//! The cache's second tier: entries shared through a remote store (an S3 bucket, say)
//! behind the local folder. A lookup that misses locally asks the remote; an entry found
//! there is downloaded into `tmp/`, checked against the checksums its `entry.json`
//! records, and renamed into the local folder, so it is then a local entry like any other.
//! A store writes the local entry first, then uploads its files with create-only puts,
//! `entry.json` last: a reader that sees `entry.json` finds every file it lists, and a
//! second writer of the same key (keys are content hashes) finds the objects there and
//! leaves them. A remote entry that fails its checksums, or lacks a file, is deleted from
//! the remote and counts as a miss: the node is recomputed and stored again.
//!
//! The store itself is behind [`RemoteTier`] (the `descry-s3` crate implements it), so the
//! framework needs no network client.

use std::path::Path;

use super::{check_file, io, key, unique_suffix, Cache, CacheError, CacheKey, Entry, EntryMeta};

/// The objects of one remote store, addressed by entry key and a name inside the entry
/// (`entry.json`, `<port>.bin`, `artifacts/<path>`). Implementations block until done.
pub trait RemoteTier: Send + Sync {
    /// Where it is, for messages (e.g. `s3://bucket/prefix`); never holds credentials.
    fn location(&self) -> String;
    /// Downloads object `name` of entry `key` into the file `to`; `Ok(false)` when the
    /// object is not there.
    fn get(&self, key: &str, name: &str, to: &Path) -> Result<bool, String>;
    /// Uploads the file `from` as object `name` of entry `key` unless that object exists;
    /// `Ok(false)` when it did (another writer stored it: keys are content hashes).
    fn put_new(&self, key: &str, name: &str, from: &Path) -> Result<bool, String>;
    /// Deletes every object of entry `key`.
    fn remove(&self, key: &str) -> Result<(), String>;
    /// The keys of the entries it holds (those with an `entry.json`).
    fn keys(&self) -> Result<Vec<String>, String>;
}

/// What a download from the remote gave.
#[derive(Debug)]
pub enum Pulled {
    /// The entry, now in the local folder.
    Entry(Entry),
    /// The remote does not hold the key.
    Absent,
    /// The remote held a damaged entry (named why); it was deleted there.
    Corrupt(String),
}

/// A remote error as a cache error.
fn remote_error(remote: &dyn RemoteTier, action: &'static str, reason: String) -> CacheError {
    CacheError::Remote { action, location: remote.location(), reason }
}

/// The object names of an entry's files: outputs, artifacts, and `entry.json` last.
fn object_names(meta: &EntryMeta) -> Vec<String> {
    let mut names: Vec<String> = meta.outputs.values().map(|o| o.file.clone()).collect();
    names.extend(meta.artifacts.iter().map(|a| format!("artifacts/{}", a.path)));
    names.push("entry.json".into());
    names
}

impl Cache {
    /// Adds `remote` as the tier behind the local folder.
    pub fn with_remote(mut self, remote: std::sync::Arc<dyn RemoteTier>) -> Self {
        self.remote = Some(remote);
        self
    }

    /// The remote tier, if any.
    pub fn remote(&self) -> Option<&dyn RemoteTier> {
        self.remote.as_deref()
    }

    /// A local miss asked of the remote: the entry when it was downloaded whole (a failure
    /// is logged and counts as a miss).
    pub(super) fn lookup_remote(&self, key: &CacheKey) -> Option<Entry> {
        self.remote.as_ref()?;
        match self.pull(key) {
            Ok(Pulled::Entry(entry)) => {
                tracing::info!(key = %key.hex(), "fetched from the remote cache");
                Some(entry)
            }
            Ok(Pulled::Absent) => None,
            Ok(Pulled::Corrupt(why)) => {
                tracing::warn!(key = %key.hex(), "the remote cache's entry is corrupt ({why}); deleted there, recomputing");
                None
            }
            Err(e) => {
                tracing::warn!("{e}; computing the node instead");
                None
            }
        }
    }

    /// Downloads entry `key` from the remote into the local folder.
    pub fn pull(&self, key: &CacheKey) -> Result<Pulled, CacheError> {
        let Some(remote) = self.remote.as_deref() else { return Ok(Pulled::Absent) };
        let hex = key.hex();
        let tmp_root = self.tmp_dir();
        std::fs::create_dir_all(&tmp_root).map_err(io("create", &tmp_root))?;
        let tmp = tmp_root.join(format!("pull-{}-{}", &hex[..16], unique_suffix()));
        std::fs::create_dir_all(&tmp).map_err(io("create", &tmp))?;
        let result = self.download(remote, &hex, &tmp);
        let outcome = match result {
            Ok(None) => Ok(Pulled::Absent),
            Ok(Some(())) => self.install(key, &tmp).map(Pulled::Entry),
            Err(Damage::Corrupt(why)) => match remote.remove(&hex) {
                Ok(()) => Ok(Pulled::Corrupt(why)),
                Err(e) => Err(remote_error(remote, "delete a corrupt entry from", format!("{why}; {e}"))),
            },
            Err(Damage::Failed(e)) => Err(e),
        };
        let _ = std::fs::remove_dir_all(&tmp);
        outcome
    }

    /// Downloads and checks every file of entry `hex` into `tmp` (`None`: not there).
    fn download(&self, remote: &dyn RemoteTier, hex: &str, tmp: &Path) -> Result<Option<()>, Damage> {
        let failed = |action, e: String| Damage::Failed(remote_error(remote, action, e));
        if !remote.get(hex, "entry.json", &tmp.join("entry.json")).map_err(|e| failed("download from", e))? {
            return Ok(None);
        }
        let text = std::fs::read_to_string(tmp.join("entry.json")).map_err(|e| Damage::Corrupt(e.to_string()))?;
        let meta: EntryMeta =
            serde_json::from_str(&text).map_err(|e| Damage::Corrupt(format!("its entry.json does not parse: {e}")))?;
        if meta.format != key::FORMAT || meta.key != hex {
            return Err(Damage::Corrupt(format!("its entry.json is for key {} in format {}", meta.key, meta.format)));
        }
        let probe = Entry { dir: tmp.to_path_buf(), meta: meta.clone() };
        for out in meta.outputs.values() {
            self.check_codec(out).map_err(Damage::Corrupt)?;
            self.fetch_checked(remote, hex, (&out.file, &tmp.join(&out.file)), (out.bytes, &out.sha256))?;
        }
        for a in &meta.artifacts {
            let to = super::artifact_path(&probe, a).map_err(|e| Damage::Corrupt(e.to_string()))?;
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|e| Damage::Failed(io("create", parent)(e)))?;
            }
            self.fetch_checked(remote, hex, (&format!("artifacts/{}", a.path), &to), (a.bytes, &a.sha256))?;
        }
        Ok(Some(()))
    }

    /// Downloads one object to `to` and checks its size and checksum.
    fn fetch_checked(
        &self,
        remote: &dyn RemoteTier,
        hex: &str,
        (name, to): (&str, &Path),
        (bytes, sha256): (u64, &str),
    ) -> Result<(), Damage> {
        let there = remote.get(hex, name, to).map_err(|e| Damage::Failed(remote_error(remote, "download from", e)))?;
        if !there {
            return Err(Damage::Corrupt(format!("`{name}` is missing")));
        }
        check_file(to, bytes, sha256).map_err(Damage::Corrupt)
    }

    /// Renames a downloaded entry into place (another process may have put it there first:
    /// theirs is as good) and returns it.
    fn install(&self, key: &CacheKey, tmp: &Path) -> Result<Entry, CacheError> {
        let dir = self.entry_dir(key);
        if let Some(parent) = dir.parent() {
            std::fs::create_dir_all(parent).map_err(io("create", parent))?;
        }
        if let Err(e) = std::fs::rename(tmp, &dir) {
            if self.lookup_local(key).is_none() {
                return Err(CacheError::Io { action: "rename into", path: dir, source: e });
            }
        }
        self.lookup_local(key).ok_or_else(|| CacheError::Corrupt {
            dir: dir.clone(),
            reason: "unreadable right after its download".into(),
        })
    }

    /// Uploads a local entry to the remote (files first, `entry.json` last); returns how
    /// many objects were new there.
    pub fn push(&self, entry: &Entry) -> Result<usize, CacheError> {
        let Some(remote) = self.remote.as_deref() else { return Ok(0) };
        let mut new = 0;
        for name in object_names(&entry.meta) {
            let path = entry.dir.join(&name);
            if remote.put_new(&entry.meta.key, &name, &path).map_err(|e| remote_error(remote, "upload to", e))? {
                new += 1;
            }
        }
        Ok(new)
    }

    /// After a local store: the entry uploaded too (a failure is logged; the local entry
    /// stays).
    pub(super) fn push_stored(&self, entry: &Entry) {
        if self.remote.is_none() {
            return;
        }
        match self.push(entry) {
            Ok(new) => tracing::debug!(key = %entry.meta.key, objects = new, "stored in the remote cache"),
            Err(e) => tracing::warn!("{e}; the entry stays in the local cache only"),
        }
    }
}

/// Why a download did not give an entry.
enum Damage {
    /// The remote entry is damaged (why).
    Corrupt(String),
    /// The remote could not be read, or the local folder written.
    Failed(CacheError),
}
