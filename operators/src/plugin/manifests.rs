//! Plugin manifests remembered by content, so that validating or describing a graph runs no
//! plugin code.
//!
//! Loading a plugin runs its code: a native library's initialisers run when it is opened,
//! and an exec plugin is a command. `descry run` (and `--load-plugins`) trust the plugins a
//! graph names and load them; each load records the plugin's manifest here, under the
//! plugin's identity: the SHA-256 of a native library's bytes, or an exec command line with
//! the contents of the files it names (its script). `descry validate` and `descry graph`
//! read only these records: they hash the library or script (reading it, never running it)
//! and take the operators' ports and params from the manifest of that exact build. A
//! rebuilt library or an edited script has a new identity and must be loaded once more.
//!
//! Records live in `plugin-manifests/` under the node cache's default folder
//! (`$DESCRY_CACHE_DIR`, else the user's cache folder), one JSON file per identity, written
//! atomically.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use descry_graph::operator::{BoundOperator, OpSpec};
use descry_graph::params::ParamIssue;
use descry_graph::{Inputs, NodeContext, OpError, Operator, Outputs};
use sha2::{Digest, Sha256};

use super::op::{complete_params, specs_from_manifest};
use super::PluginError;

/// The folder of manifest records.
pub fn store_dir() -> PathBuf {
    descry_graph::cache::Cache::default_root().join("plugin-manifests")
}

/// The SHA-256 of a native library's bytes (read, never loaded): its operators'
/// fingerprint in cache keys, and with [`native_identity`] the name of its manifest.
pub fn library_digest(path: &Path) -> Result<String, PluginError> {
    descry_graph::cache::key::file_sha256(path)
        .map_err(|e| PluginError::Load { path: path.to_path_buf(), reason: e.to_string() })
}

/// The identity of a native library, from its [`library_digest`].
pub fn native_identity(digest: &str) -> String {
    format!("native {digest}")
}

/// The identity of an exec plugin, from its fingerprint (its command line with the digests
/// of the files it names, `exec::fingerprint`).
pub fn exec_identity(fingerprint: &str) -> String {
    format!("exec {fingerprint}")
}

fn record_path(dir: &Path, identity: &str) -> PathBuf {
    let digest = Sha256::digest(identity.as_bytes());
    let hex: String = digest.iter().take(16).map(|b| format!("{b:02x}")).collect();
    dir.join(format!("{hex}.json"))
}

/// Remembers `manifest` for `identity` (after a trusted load). A failure to write only
/// means that validation will ask for the plugin to be loaded again, so it is a warning.
pub fn remember(dir: &Path, identity: &str, manifest: &str) {
    let record = serde_json::json!({"identity": identity, "manifest": manifest});
    let path = record_path(dir, identity);
    if let Err(e) = descry_graph::rundir::write_atomic(&path, record.to_string().as_bytes()) {
        tracing::warn!(file = %path.display(), error = %e, "cannot remember the plugin's manifest");
    }
}

/// The manifest remembered for `identity`, if any.
pub fn recall(dir: &Path, identity: &str) -> Option<String> {
    let text = descry_graph::files::read_text(&record_path(dir, identity), 16 << 20).ok()?;
    let record: serde_json::Value = serde_json::from_str(&text).ok()?;
    (record["identity"] == identity).then(|| record["manifest"].as_str().map(str::to_string)).flatten()
}

/// The operators of a plugin as its remembered manifest declares them, for validation:
/// their specs and param checks are the plugin's own, and they never run.
pub fn described(
    dir: &Path,
    identity: &str,
    shown: &Path,
    provider: &str,
) -> Result<Vec<Arc<dyn Operator>>, PluginError> {
    let Some(manifest) = recall(dir, identity) else {
        return Err(PluginError::NotLoaded { path: shown.to_path_buf() });
    };
    let specs = specs_from_manifest(&manifest, provider)
        .map_err(|reason| PluginError::Descriptor { path: shown.to_path_buf(), reason })?;
    Ok(specs.into_iter().map(|spec| Arc::new(Described { spec }) as Arc<dyn Operator>).collect())
}

/// A plugin operator known from its manifest only (validation and `descry graph`).
struct Described {
    spec: OpSpec,
}

impl Operator for Described {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }

    fn bind(&self, params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        let params = complete_params(&self.spec, params)?;
        Ok(Box::new(BoundDescribed { params, name: self.spec.name.clone() }))
    }
}

struct BoundDescribed {
    params: serde_json::Value,
    name: String,
}

impl BoundOperator for BoundDescribed {
    fn params(&self) -> serde_json::Value {
        self.params.clone()
    }

    fn run(&self, _inputs: &Inputs, _ctx: &NodeContext) -> Result<Outputs, OpError> {
        Err(OpError::failed(format!(
            "`{}` was described from its plugin's manifest for validation; `descry run` loads the plugin to run it",
            self.name
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_is_recalled_only_for_its_identity() {
        let tmp = tempfile::tempdir().unwrap();
        let manifest = r#"{"operators": [{"name": "x.op", "doc": "an op", "outputs": [{"name": "frames", "type": "frames", "doc": "f"}]}]}"#;
        assert!(recall(tmp.path(), "native abc").is_none());
        remember(tmp.path(), "native abc", manifest);
        assert_eq!(recall(tmp.path(), "native abc").as_deref(), Some(manifest));
        assert!(recall(tmp.path(), "native abd").is_none());
        let ops = described(tmp.path(), "native abc", Path::new("lib.so"), "plugin lib.so").unwrap();
        assert_eq!(ops[0].spec().name, "x.op");
        let e = described(tmp.path(), "native other", Path::new("lib.so"), "p").err().unwrap().to_string();
        assert!(e.contains("--load-plugins"), "{e}");
    }
}
