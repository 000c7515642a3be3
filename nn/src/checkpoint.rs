//! Network checkpoints as SafeTensors files (burn-store), written atomically; loading
//! checks that the file matches the architecture.

use std::io::Write;
use std::path::Path;

use burn::module::Module;
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};

use super::fcn::Fcn;
use super::model::Architecture;

/// Writes the network's weights to `path` (temporary file + rename).
pub fn save(net: &Fcn, path: &Path) -> Result<(), String> {
    save_module(net, path)
}

/// Writes any module's weights to `path` as SafeTensors (temporary file + rename).
pub fn save_module<M: Module>(net: &M, path: &Path) -> Result<(), String> {
    write_bytes(&module_bytes(net)?, path)
}

/// Writes SafeTensors bytes from [`module_bytes`] to `path` (its folder made if missing): a
/// temporary file in the same folder, flushed to disk and renamed over `path`, so a reader
/// sees the old file or the whole new one.
pub fn write_bytes(bytes: &[u8], path: &Path) -> Result<(), String> {
    let fail = |e: std::io::Error| format!("cannot write checkpoint `{}`: {e}", path.display());
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(folder).map_err(fail)?;
    let mut file = tempfile::NamedTempFile::new_in(folder).map_err(fail)?;
    file.write_all(bytes).map_err(fail)?;
    file.as_file().sync_all().map_err(fail)?;
    file.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}

/// Loads checkpoint `path` into `net`, refusing a file that is missing, unreadable, or
/// does not fit exactly (`what` names the network in messages).
pub fn load_module<M: Module>(net: &mut M, path: &Path, what: &str) -> Result<(), String> {
    if !path.is_file() {
        return Err(format!("checkpoint `{}` does not exist", path.display()));
    }
    let store = SafetensorsStore::from_file(path);
    apply(net, store, &format!("checkpoint `{}`", path.display()), what)
}

/// The network's weights as SafeTensors bytes (the bytes [`save_module`] writes).
pub fn module_bytes<M: Module>(net: &M) -> Result<Vec<u8>, String> {
    // One metadata entry only: the format keeps metadata in a hash map, and several entries
    // would be written in a different order each time (same weights, different bytes).
    let mut store = SafetensorsStore::from_bytes(None).clear_metadata().metadata("producer", "descry (burn 0.22)");
    net.save_into(&mut store).map_err(|e| format!("cannot serialise the network: {e}"))?;
    store.get_bytes().map_err(|e| format!("cannot serialise the network: {e}"))
}

/// Loads SafeTensors `bytes` (named `source` in messages, e.g. "the weights from node
/// `train`") into `net`, with the checks of [`load_module`].
pub fn load_module_bytes<M: Module>(net: &mut M, bytes: Vec<u8>, source: &str, what: &str) -> Result<(), String> {
    apply(net, SafetensorsStore::from_bytes(Some(bytes)), source, what)
}

fn apply<M: Module>(net: &mut M, store: SafetensorsStore, source: &str, what: &str) -> Result<(), String> {
    let mut store = store.allow_partial(false).validate(true);
    let result = net.load_from(&mut store).map_err(|e| match e {
        // Readable tensors of other shapes: another network's weights.
        burn::store::SafetensorsStoreError::ValidationFailed(m) => format!("{source} does not fit {what}: {m}"),
        // Readable, but without this network's tensors: another network's weights.
        burn::store::SafetensorsStoreError::TensorNotFound(name) => {
            let name = if name.is_empty() { "its tensors".to_string() } else { format!("tensor `{name}`") };
            format!("{source} does not fit {what}: {name} not found (another network's weights?)")
        }
        other => format!("cannot read {source} (corrupt, or not SafeTensors): {other}"),
    })?;
    if !result.missing.is_empty() || !result.errors.is_empty() || !result.unused.is_empty() {
        let first = result
            .missing
            .first()
            .map(|(p, _)| format!("missing `{p}`"))
            .or_else(|| result.errors.first().map(|e| format!("{e:?}")))
            .or_else(|| result.unused.first().map(|u| format!("unexpected `{u}`")))
            .unwrap_or_default();
        return Err(format!(
            "{source} does not fit {what}: {} missing, {} mismatched, {} unexpected tensors (first: {first})",
            result.missing.len(),
            result.errors.len(),
            result.unused.len()
        ));
    }
    Ok(())
}

/// A network of architecture `arch` with the weights of checkpoint `path`.
pub fn load(arch: Architecture, path: &Path, device: &Device) -> Result<Fcn, String> {
    let mut net = arch.network(device, 0);
    load_module(&mut net, path, &arch.describe())?;
    Ok(net)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fcn::{images_to_tensor, Decoder, Encoder};

    #[test]
    fn save_load_round_trip_and_clear_errors() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Batchnorm, dim: 3 };
        let net = arch.network(&device, 3);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ck/epoch-000.safetensors");
        save(&net, &path).unwrap();
        let back = load(arch, &path, &device).unwrap();
        let img = image::RgbImage::from_fn(32, 32, |x, y| image::Rgb([x as u8 * 8, y as u8 * 8, 50]));
        let a = net.valid().forward(images_to_tensor(&[&img], &device)).into_data().try_into_vec::<f32>().unwrap();
        let b = back.valid().forward(images_to_tensor(&[&img], &device)).into_data().try_into_vec::<f32>().unwrap();
        assert_eq!(a, b, "a loaded checkpoint computes the same descriptors");

        let wrong = Architecture { dim: 16, ..arch };
        let e = load(wrong, &path, &device).unwrap_err();
        assert!(e.contains("does not fit") || e.contains("cannot read"), "{e}");
        let other_decoder = Architecture { decoder: Decoder::Plain, ..arch };
        let e = load(other_decoder, &path, &device).unwrap_err();
        assert!(e.contains("does not fit a resnet18 network (plain decoder) with 3 channels"), "{e}");
        let corrupt = dir.path().join("corrupt.safetensors");
        std::fs::write(&corrupt, b"not safetensors at all").unwrap();
        let e = load(arch, &corrupt, &device).unwrap_err();
        assert!(e.contains("corrupt.safetensors"), "{e}");
        assert!(load(arch, &dir.path().join("none.safetensors"), &device).unwrap_err().contains("does not exist"));
    }
}
