//! Network checkpoints as SafeTensors files (burn-store), written atomically; loading
//! checks that the file matches the architecture. Descriptor networks' checkpoints record
//! their architecture and training steps in the file's metadata ([`CheckpointInfo`]), so
//! they load without being told what they hold.

use std::io::Write;
use std::path::Path;

use burn::module::Module;
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};

use super::fcn::Fcn;
use super::model::Architecture;

/// The metadata key of [`CheckpointInfo`] (the file's only metadata entry).
const INFO_KEY: &str = "descry";

/// What a descriptor network's checkpoint holds, recorded in its metadata.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckpointInfo {
    /// Encoder, decoder and descriptor channels.
    pub architecture: Architecture,
    /// Optimiser steps the weights were trained for.
    pub steps: usize,
}

/// The JSON text stored under [`INFO_KEY`]: the record plus what a reader outside descry
/// needs (producer, input normalisation, output layout).
fn info_json(info: &CheckpointInfo) -> Result<String, String> {
    let value = serde_json::json!({
        "producer": "descry (burn 0.22)",
        "architecture": info.architecture,
        "steps": info.steps,
        "input": "N×3×H×W float32, RGB / 255 normalised by ImageNet's mean [0.485, 0.456, 0.406] and std [0.229, 0.224, 0.225]",
        "output": "N×D×H×W float32, each pixel's D-vector of unit length",
    });
    serde_json::to_string(&value).map_err(|e| format!("cannot describe the checkpoint: {e}"))
}

/// A descriptor network's weights as SafeTensors bytes with `info` in the metadata.
pub fn fcn_bytes<M: Module>(net: &M, info: &CheckpointInfo) -> Result<Vec<u8>, String> {
    let mut store = SafetensorsStore::from_bytes(None).clear_metadata().metadata(INFO_KEY, info_json(info)?);
    net.save_into(&mut store).map_err(|e| format!("cannot serialise the network: {e}"))?;
    store.get_bytes().map_err(|e| format!("cannot serialise the network: {e}"))
}

/// The record of checkpoint `path`: `None` for a SafeTensors file without one (written
/// before checkpoints had it, or by another program); an error for a file that is missing
/// or not SafeTensors.
pub fn read_info(path: &Path) -> Result<Option<CheckpointInfo>, String> {
    use std::io::Read;
    let fail = |why: String| format!("cannot read checkpoint `{}`: {why}", path.display());
    let mut file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut len = [0u8; 8];
    file.read_exact(&mut len).map_err(|_| fail("too short for SafeTensors".into()))?;
    let len = u64::from_le_bytes(len);
    let size = file.metadata().map_err(|e| fail(e.to_string()))?.len();
    if len == 0 || len > 100 << 20 || len + 8 > size {
        return Err(fail("not SafeTensors (corrupt header length)".into()));
    }
    let mut header = vec![0u8; len as usize];
    file.read_exact(&mut header).map_err(|e| fail(e.to_string()))?;
    let header: serde_json::Value =
        serde_json::from_slice(&header).map_err(|e| fail(format!("not SafeTensors (header: {e})")))?;
    let Some(text) = header.get("__metadata__").and_then(|m| m.get(INFO_KEY)).and_then(|v| v.as_str()) else {
        return Ok(None);
    };
    let record: serde_json::Value =
        serde_json::from_str(text).map_err(|e| fail(format!("its descry record is not JSON: {e}")))?;
    serde_json::from_value(serde_json::json!({"architecture": record["architecture"], "steps": record["steps"]}))
        .map(Some)
        .map_err(|e| fail(format!("its descry record is malformed: {e}")))
}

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

/// What the caller asks of a checkpoint: each part of the architecture, or `None` to take
/// the file's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Asked {
    /// Encoder asked for.
    pub encoder: Option<super::fcn::Encoder>,
    /// Decoder asked for.
    pub decoder: Option<super::fcn::Decoder>,
    /// Descriptor channels asked for.
    pub dim: Option<usize>,
}

impl Asked {
    /// The architecture asked for, `base`'s parts where nothing is.
    pub fn or(self, base: Architecture) -> Architecture {
        Architecture {
            encoder: self.encoder.unwrap_or(base.encoder),
            decoder: self.decoder.unwrap_or(base.decoder),
            dim: self.dim.unwrap_or(base.dim),
        }
    }
}

/// The network in checkpoint `path` and its record. With a record, the architecture is the
/// file's and a part of `asked` that differs is refused in one sentence naming both; without
/// one (older files), `asked` with `fallback` for what it leaves open must fit the tensors.
pub fn load_described(
    path: &Path,
    asked: Asked,
    fallback: Architecture,
    device: &Device,
) -> Result<(Fcn, CheckpointInfo), String> {
    if !path.is_file() {
        return Err(format!("checkpoint `{}` does not exist", path.display()));
    }
    let info = match read_info(path)? {
        Some(info) => {
            let held = info.architecture;
            let wanted = asked.or(held);
            if wanted != held {
                return Err(format!(
                    "checkpoint `{}` holds {}, and {} was asked for",
                    path.display(),
                    held.describe(),
                    wanted.describe()
                ));
            }
            info
        }
        None => CheckpointInfo { architecture: asked.or(fallback), steps: 0 },
    };
    Ok((load(info.architecture, path, device)?, info))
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

    #[test]
    fn checkpoints_record_what_they_hold() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Resize, dim: 4 };
        let net = arch.network(&device, 1);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("described.safetensors");
        let info = CheckpointInfo { architecture: arch, steps: 42 };
        write_bytes(&fcn_bytes(&net, &info).unwrap(), &path).unwrap();
        assert_eq!(read_info(&path).unwrap(), Some(info));
        assert_eq!(fcn_bytes(&net, &info).unwrap(), fcn_bytes(&net, &info).unwrap(), "the same bytes each time");
        // Nothing asked: the file's network; asked what it holds: the same.
        let fallback = Architecture { encoder: Encoder::Resnet34, decoder: Decoder::Batchnorm, dim: 16 };
        let (_, got) = load_described(&path, Asked::default(), fallback, &device).unwrap();
        assert_eq!(got, info);
        let same = Asked { encoder: Some(Encoder::Resnet18), decoder: Some(Decoder::Resize), dim: Some(4) };
        assert_eq!(load_described(&path, same, fallback, &device).unwrap().1, info);
        let e = load_described(&path, Asked { dim: Some(8), ..Asked::default() }, fallback, &device).unwrap_err();
        assert!(
            e.ends_with("holds a resnet18 network (resize decoder) with 4 channels, and a resnet18 network (resize decoder) with 8 channels was asked for"),
            "{e}"
        );
        // A file without the record (older checkpoints): the params (and defaults) must fit.
        let old = dir.path().join("old.safetensors");
        save(&net, &old).unwrap();
        assert_eq!(read_info(&old).unwrap(), None);
        let asked = Asked { encoder: Some(Encoder::Resnet18), decoder: Some(Decoder::Resize), dim: Some(4) };
        assert_eq!(load_described(&old, asked, fallback, &device).unwrap().1.steps, 0);
        let e = load_described(&old, Asked::default(), fallback, &device).unwrap_err();
        assert!(e.contains("does not fit a resnet34 network"), "{e}");
        let short = dir.path().join("short.safetensors");
        std::fs::write(&short, b"abc").unwrap();
        assert!(read_info(&short).unwrap_err().contains("too short"), "a corrupt file is an error");
    }
}
