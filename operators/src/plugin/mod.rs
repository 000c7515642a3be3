//! Plugins: native libraries (a `cdylib` built against `descry-plugin`: loaded, its
//! descriptor checked, each operator turned into an [`Operator`] the registry holds like a
//! built-in) and out-of-process commands in any language ([`exec`]).
//!
//! Values cross the boundary as copies (descry → plugin buffers for the call; the
//! plugin's result copied into descry's types and freed by the plugin at once), so no
//! value ever points into a library. Each operator keeps the library loaded (`Arc`), so a
//! library is never unloaded while an operator or a running node of it exists.

mod convert;
pub mod exec;
pub mod manifests;
mod op;

use std::ffi::CStr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use descry_graph::registry::{Registry, RegistryError};
use descry_graph::Operator;
use descry_plugin::abi::{RawPlugin, ABI_VERSION, ENTRY_SYMBOL};

pub use op::PluginOperator;

/// Why a plugin could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum PluginError {
    /// The file is missing or not a loadable library.
    #[error("cannot load plugin `{path}`: {reason}")]
    Load {
        /// The library.
        path: PathBuf,
        /// The loader's message.
        reason: String,
    },
    /// The library lacks the entry point.
    #[error("`{path}` is not a descry plugin: it exports no `descry_plugin_entry_v1` (build it with descry-plugin's `export_plugin!`)")]
    NoEntry {
        /// The library.
        path: PathBuf,
    },
    /// The plugin speaks another ABI version.
    #[error("plugin `{path}` speaks plugin ABI v{found} (descry-plugin {crate_version}); this descry speaks v{expected}: rebuild the plugin against this descry's descry-plugin crate")]
    Abi {
        /// The library.
        path: PathBuf,
        /// Its ABI version.
        found: u32,
        /// Ours.
        expected: u32,
        /// The descry-plugin version it was built with.
        crate_version: String,
    },
    /// The descriptor is malformed.
    #[error("plugin `{path}` has an invalid descriptor: {reason}")]
    Descriptor {
        /// The library.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Validation met a plugin whose manifest it does not know (see [`manifests`]).
    #[error("plugin `{path}` was not loaded: validating or describing a graph runs no plugin code, and this build of the plugin has not been loaded by descry before, so its operators are unknown; `descry run` loads it (running its code), as does `--load-plugins` here, and its manifest is then remembered")]
    NotLoaded {
        /// The library, or the exec command line.
        path: PathBuf,
    },
    /// An operator name is taken.
    #[error("plugin `{path}`: {source}")]
    Register {
        /// The library.
        path: PathBuf,
        /// The registry's refusal.
        source: RegistryError,
    },
}

/// A loaded library and its descriptor.
pub(crate) struct Library {
    pub(crate) path: PathBuf,
    pub(crate) plugin: *const RawPlugin,
    _lib: libloading::Library,
}

// The descriptor is immutable static data of the library, and its functions are
// thread-safe by contract (the descry-plugin runtime holds no mutable shared state).
unsafe impl Send for Library {}
unsafe impl Sync for Library {}

/// Loads the plugin at `path` and returns its operators (not yet registered).
pub fn load(path: &Path) -> Result<Vec<Arc<dyn Operator>>, PluginError> {
    let path = path.to_path_buf();
    if !path.is_file() {
        return Err(PluginError::Load { path, reason: "no such file".into() });
    }
    // Loading runs the library's initialisers: plugins are trusted code, like built-ins.
    let lib = unsafe { libloading::Library::new(&path) }
        .map_err(|e| PluginError::Load { path: path.clone(), reason: e.to_string() })?;
    let plugin = unsafe {
        let entry: libloading::Symbol<unsafe extern "C" fn() -> *const RawPlugin> =
            lib.get(ENTRY_SYMBOL).map_err(|_| PluginError::NoEntry { path: path.clone() })?;
        entry()
    };
    if plugin.is_null() {
        return Err(PluginError::Descriptor { path, reason: "the entry point returned no descriptor".into() });
    }
    let raw = unsafe { &*plugin };
    let text = |p: *const std::ffi::c_char| -> String {
        if p.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    if raw.abi_version != ABI_VERSION {
        return Err(PluginError::Abi {
            path,
            found: raw.abi_version,
            expected: ABI_VERSION,
            crate_version: text(raw.crate_version),
        });
    }
    let manifest = text(raw.manifest);
    let digest = manifests::library_digest(&path)?;
    manifests::remember(&manifests::store_dir(), &manifests::native_identity(&digest), &manifest);
    let library = Arc::new(Library { path: path.clone(), plugin, _lib: lib });
    op::from_manifest(&manifest, &library, &digest)
        .map_err(|reason| PluginError::Descriptor { path, reason })
        .map(|ops| ops.into_iter().map(|o| Arc::new(o) as Arc<dyn Operator>).collect())
}

/// Loads the plugin at `path` and registers its operators; returns their names.
pub fn register(registry: &mut Registry, path: &Path) -> Result<Vec<String>, PluginError> {
    register_all(registry, path, load(path)?)
}

/// Registers the operators of the native plugin at `path` as its remembered manifest
/// declares them, without loading it ([`manifests`]): for validation, which runs no plugin
/// code.
pub fn register_described(registry: &mut Registry, path: &Path) -> Result<Vec<String>, PluginError> {
    let identity = manifests::native_identity(&manifests::library_digest(path)?);
    let provider = format!("plugin {}", path.display());
    let ops = manifests::described(&manifests::store_dir(), &identity, path, &provider)?;
    register_all(registry, path, ops)
}

/// [`register_described`] for an exec plugin: nothing is started.
pub fn register_exec_described(registry: &mut Registry, cmd: &exec::ExecCommand) -> Result<Vec<String>, PluginError> {
    let shown = PathBuf::from(cmd.argv.join(" "));
    let provider = format!("exec {}", cmd.argv.join(" "));
    let identity = manifests::exec_identity(&exec::fingerprint(cmd));
    let ops = manifests::described(&manifests::store_dir(), &identity, &shown, &provider)?;
    register_all(registry, &shown, ops)
}

/// Starts the exec plugin `cmd`, asks for its operators and registers them.
pub fn register_exec(registry: &mut Registry, cmd: &exec::ExecCommand) -> Result<Vec<String>, PluginError> {
    let ops = exec::load(cmd)?.into_iter().map(|o| Arc::new(o) as Arc<dyn Operator>).collect();
    register_all(registry, Path::new(&cmd.argv.join(" ")), ops)
}

fn register_all(registry: &mut Registry, path: &Path, ops: Vec<Arc<dyn Operator>>) -> Result<Vec<String>, PluginError> {
    let names: Vec<String> = ops.iter().map(|o| o.spec().name.clone()).collect();
    // Check every name first, so a refused plugin registers nothing.
    let mut probe = registry.clone();
    for op in &ops {
        probe.register(op.clone()).map_err(|source| PluginError::Register { path: path.to_path_buf(), source })?;
    }
    for op in ops {
        registry.register(op).map_err(|source| PluginError::Register { path: path.to_path_buf(), source })?;
    }
    Ok(names)
}
