//! Taking a trained descriptor network out of descry: its checkpoint as an ONNX model
//! ([`onnx`]), for OpenCV's dnn module, ONNX Runtime and the like, and as SafeTensors in
//! PyTorch layout ([`torch`]).

mod fcn;
mod onnx;
mod proto;

use std::collections::HashMap;
use std::path::Path;

pub use self::fcn::Tensors;
use self::onnx::Weight;
pub use self::onnx::OPSET;
use crate::checkpoint::{read_info, CheckpointInfo};

/// The input normalisation an exported network expects (that of
/// [`crate::fcn::images_to_tensor`]).
pub const NORMALISATION: &str =
    "RGB / 255, then per channel minus ImageNet's mean [0.485, 0.456, 0.406] and divided by its std [0.229, 0.224, 0.225]";

/// The `f32` tensors of SafeTensors `bytes` (from `source`, for errors).
pub fn tensors(bytes: &[u8], source: &str) -> Result<Tensors, String> {
    let st = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| format!("`{source}` is not a SafeTensors checkpoint ({e})"))?;
    let mut map = HashMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(format!(
                "`{source}`: tensor `{name}` is {:?}; the exporter reads float32 checkpoints",
                view.dtype()
            ));
        }
        let values = view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        map.insert(name, Weight { dims: view.shape().to_vec(), values });
    }
    Ok(Tensors(map))
}

/// The descriptor network of checkpoint `path` and its record (the architecture from the
/// file's record, or, for files without one, from its tensors; 0 steps then).
pub fn read_checkpoint(path: &Path) -> Result<(Tensors, CheckpointInfo), String> {
    let info = read_info(path)?;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read checkpoint `{}`: {e}", path.display()))?;
    let t = tensors(&bytes, &path.display().to_string())?;
    let info = match info {
        Some(info) => info,
        None => CheckpointInfo {
            architecture: fcn::infer(&t).map_err(|e| format!("cannot export `{}`: {e}", path.display()))?,
            steps: 0,
        },
    };
    Ok((t, info))
}

/// The ONNX model (opset [`OPSET`]) of the network in checkpoint `path` for
/// `width`×`height` inputs: input `image` `N×3×H×W` float32 normalised as [`NORMALISATION`]
/// says, output `descriptors` `N×D×H×W`, unit length per pixel. The model's metadata
/// records the architecture, training steps, input size and normalisation.
pub fn onnx(path: &Path, width: usize, height: usize) -> Result<(Vec<u8>, CheckpointInfo), String> {
    let (t, info) = read_checkpoint(path)?;
    let a = info.architecture;
    let metadata = [
        ("architecture", a.describe()),
        ("encoder", a.encoder.name().to_string()),
        ("decoder", a.decoder.name().to_string()),
        ("dim", a.dim.to_string()),
        ("steps", info.steps.to_string()),
        ("input_size", format!("{width}x{height}")),
        ("normalisation", NORMALISATION.to_string()),
    ];
    let bytes = fcn::onnx(a, &t, width, height, &metadata)
        .map_err(|e| format!("cannot export `{}` ({}): {e}", path.display(), a.describe()))?;
    Ok((bytes, info))
}

/// Writes the network of checkpoint `path` to `out` as SafeTensors in PyTorch layout
/// ([`crate::pretrained::save_torch`]: torchvision names for the encoder), with the
/// architecture, training steps and input normalisation in the file's metadata.
pub fn torch(path: &Path, out: &Path) -> Result<CheckpointInfo, String> {
    let (_, info) = read_checkpoint(path)?;
    let a = info.architecture;
    let net = crate::checkpoint::load(a, path, &burn::prelude::Device::flex())?;
    let metadata = [
        ("format", "descry FCN in PyTorch layout (docs/cli.md, Export)".to_string()),
        ("architecture", a.describe()),
        ("encoder", a.encoder.name().to_string()),
        ("decoder", a.decoder.name().to_string()),
        ("dim", a.dim.to_string()),
        ("steps", info.steps.to_string()),
        ("normalisation", NORMALISATION.to_string()),
    ];
    crate::pretrained::save_torch(&net, a.encoder, &metadata, out)?;
    Ok(info)
}
