//! The `model` value: a descriptor network with its architecture, shared between nodes.

use std::sync::Mutex;

use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use descry_graph::cache::{ByteReader, ByteWriter, CodecError, ValueCodec};
use descry_graph::value::{PortValue, TypedValue, Value, ValueType};
use serde::{Deserialize, Serialize};

use super::fcn::{images_to_tensor, Decoder, Encoder, Fcn};
use crate::types::{DescriptorMap, DescriptorValues, Precision};

/// The architecture of a descriptor network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Architecture {
    /// Encoder.
    pub encoder: Encoder,
    /// Decoder layout (absent in values written before it existed: descry's batch-norm one).
    #[serde(default)]
    pub decoder: Decoder,
    /// Descriptor channels.
    pub dim: usize,
}

impl Architecture {
    /// A network of this architecture drawn from `seed` (see [`Fcn::seeded`]).
    pub fn network(&self, device: &Device, seed: u64) -> Fcn {
        Fcn::seeded_with(self.encoder, self.decoder, self.dim, device, seed)
    }

    /// How messages name it: "a Resnet34 network (batchnorm decoder) with 16 channels".
    pub fn describe(&self) -> String {
        format!("a {:?} network ({} decoder) with {} channels", self.encoder, self.decoder.name(), self.dim)
    }
}

/// Test-time flip averaging (`model.describe`'s `flips`): each frame is also described
/// flipped, the flipped descriptor image flipped back, and the unit descriptors of all the
/// passes summed and renormalised per pixel. `sample.pairs` trains descriptors that flips
/// leave in place (B flipped, its coordinates with it), so the passes describe the same
/// points; averaging them can lower what one pass alone gets wrong (at 320×240 it barely
/// moved the paper's tables: docs/results.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flips {
    /// One pass per frame (the paper's).
    #[default]
    None,
    /// Two passes: the frame and its mirror image (left-right).
    Horizontal,
    /// Two passes: the frame and its upside-down image.
    Vertical,
    /// Four passes: the frame, left-right, upside-down and both.
    Both,
}

impl Flips {
    /// The passes, each as (left-right, upside-down) flips of the frame; the first is the frame itself.
    pub fn passes(self) -> &'static [(bool, bool)] {
        match self {
            Flips::None => &[(false, false)],
            Flips::Horizontal => &[(false, false), (true, false)],
            Flips::Vertical => &[(false, false), (false, true)],
            Flips::Both => &[(false, false), (true, false), (false, true), (true, true)],
        }
    }
}

/// `x` (`[N, C, H, W]`) flipped left-right and/or upside-down.
fn flipped(x: Tensor<4>, (horizontal, vertical): (bool, bool)) -> Tensor<4> {
    match (horizontal, vertical) {
        (false, false) => x,
        (true, false) => x.flip([3]),
        (false, true) => x.flip([2]),
        (true, true) => x.flip([2, 3]),
    }
}

/// A descriptor network, its architecture and how it was made (it runs on whichever backend a node asks for).
pub struct DescriptorModel {
    /// Architecture.
    pub arch: Architecture,
    /// The network (a lock, because burn modules are used from one thread at a time).
    pub net: Mutex<Fcn>,
    /// Optimiser steps it was trained for (0 = untrained).
    pub steps: usize,
}

impl DescriptorModel {
    /// Descriptors of `images` (all of one size), in inference mode, `batch` at a time, on
    /// `device`, averaged over the passes of `flips`, stored at `precision`.
    pub fn describe(
        &self,
        images: &[&image::RgbImage],
        batch: usize,
        device: &Device,
        flips: Flips,
        precision: Precision,
    ) -> Result<Vec<DescriptorMap>, String> {
        let net = self.net.lock().unwrap_or_else(|e| e.into_inner()).valid().to_device(device);
        let mut out = Vec::with_capacity(images.len());
        for chunk in images.chunks(batch.max(1)) {
            let input = images_to_tensor(chunk, device);
            let desc = match flips {
                // One pass as before: no renormalisation, so its numbers stay the same to the bit.
                Flips::None => net.forward(input),
                _ => {
                    let sum = flips
                        .passes()
                        .iter()
                        .map(|&pass| flipped(net.forward(flipped(input.clone(), pass)), pass))
                        .reduce(|a, b| a + b)
                        .expect("every flip setting has at least one pass");
                    let norm = sum.clone().powi_scalar(2).sum_dim(1).sqrt().clamp_min(1e-12);
                    sum / norm
                }
            };
            let [n, d, h, w] = desc.dims();
            // [N, D, H, W] → [N, H, W, D]: pixel-interleaved maps.
            let data = desc
                .permute([0, 2, 3, 1])
                .into_data()
                .try_into_vec::<f32>()
                .map_err(|e| format!("cannot read the network's output as float32: {e:?}"))?;
            for k in 0..n {
                let plane = h * w * d;
                out.push(DescriptorMap {
                    width: w as u32,
                    height: h as u32,
                    dim: d,
                    values: DescriptorValues::from_f32(data[k * plane..(k + 1) * plane].to_vec(), precision),
                });
            }
        }
        Ok(out)
    }
}

impl PortValue for DescriptorModel {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        format!("{:?} FCN, {} channels, {} training steps", self.arch.encoder, self.arch.dim, self.steps)
    }
}

impl TypedValue for DescriptorModel {
    const TYPE: ValueType = ValueType { name: "model", doc: "a dense descriptor network (architecture and weights)" };
}

/// Cache codec of [`DescriptorModel`]: architecture, training steps and the weights as
/// SafeTensors bytes (decoded onto `flex`; nodes move the network to their own device).
pub struct ModelCodec;

impl ValueCodec for ModelCodec {
    fn value_type(&self) -> ValueType {
        DescriptorModel::TYPE
    }

    fn version(&self) -> u32 {
        1
    }

    fn encode(&self, value: &Value, out: &mut ByteWriter) -> Result<(), CodecError> {
        let model = value.get::<DescriptorModel>().ok_or_else(|| CodecError("not a model".into()))?;
        let net = model.net.lock().unwrap_or_else(|e| e.into_inner());
        let mut store = SafetensorsStore::from_bytes(None).clear_metadata().metadata("producer", "descry (burn 0.22)");
        net.save_into(&mut store).map_err(|e| CodecError(format!("cannot serialise the network: {e}")))?;
        let bytes = store.get_bytes().map_err(|e| CodecError(format!("cannot serialise the network: {e}")))?;
        out.str(&serde_json::to_string(&model.arch).map_err(|e| CodecError(e.to_string()))?);
        out.usize(model.steps);
        out.bytes(&bytes);
        Ok(())
    }

    fn decode(&self, input: &mut ByteReader<'_>) -> Result<Value, CodecError> {
        let arch: Architecture =
            serde_json::from_str(&input.str()?).map_err(|e| CodecError(format!("architecture: {e}")))?;
        let steps = input.usize()?;
        let bytes = input.bytes()?.to_vec();
        let device = Device::flex();
        let mut net = arch.network(&device, 0);
        let mut store = SafetensorsStore::from_bytes(Some(bytes)).allow_partial(false).validate(true);
        let applied = net.load_from(&mut store).map_err(|e| CodecError(format!("weights: {e}")))?;
        if !applied.missing.is_empty() || !applied.errors.is_empty() || !applied.unused.is_empty() {
            return Err(CodecError(format!("the weights do not fit {}", arch.describe())));
        }
        Ok(Value::new(DescriptorModel { arch, net: Mutex::new(net.valid()), steps }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::fcn::Encoder;

    #[test]
    fn the_cache_codec_keeps_weights_and_batchnorm_state() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Plain, dim: 3 };
        let model = DescriptorModel { arch, net: Mutex::new(arch.network(&device, 5).valid()), steps: 7 };
        let value = Value::new(model);
        let mut w = ByteWriter::new();
        ModelCodec.encode(&value, &mut w).unwrap();
        let bytes = w.into_bytes();
        let back = ModelCodec.decode(&mut ByteReader::new(&bytes)).unwrap();
        let (a, b) = (value.get::<DescriptorModel>().unwrap(), back.get::<DescriptorModel>().unwrap());
        assert_eq!((b.arch, b.steps), (arch, 7));
        let img = image::RgbImage::from_fn(32, 32, |x, y| image::Rgb([x as u8 * 8, y as u8 * 8, 90]));
        let da = a.describe(&[&img], 1, &device, Flips::None, Precision::F32).unwrap();
        let db = b.describe(&[&img], 1, &device, Flips::None, Precision::F32).unwrap();
        assert_eq!(da, db, "the decoded network computes the same descriptors");
        let half = a.describe(&[&img], 1, &device, Flips::None, Precision::F16).unwrap();
        assert_eq!(half[0].values.memory() * 2, da[0].values.memory());
        for (h, f) in half[0].values.to_f32().iter().zip(da[0].values.to_f32().iter()) {
            assert!((h - f).abs() <= f.abs() / 2048.0 + 1e-7, "float16 {h} for float32 {f}");
        }
        assert!(ModelCodec.decode(&mut ByteReader::new(&bytes[..bytes.len() / 2])).is_err());
    }

    #[test]
    fn flip_averaging_is_flip_equivariant_and_unit_length() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Resize, dim: 4 };
        let model = DescriptorModel { arch, net: Mutex::new(arch.network(&device, 3).valid()), steps: 0 };
        // 37×29 is padded inside the network, so a pass on the mirror image is not the
        // mirror of a pass on the image; the average over the passes is.
        let img = image::RgbImage::from_fn(37, 29, |x, y| image::Rgb([(x * 7) as u8, (y * 9) as u8, (x * y) as u8]));
        let mirror = image::imageops::flip_horizontal(&img);
        let upside = image::imageops::flip_vertical(&img);
        let describe =
            |i: &image::RgbImage, f: Flips| model.describe(&[i], 1, &device, f, Precision::F32).unwrap().remove(0);
        let at = |m: &DescriptorMap, x: u32, y: u32| {
            let i = ((y * m.width + x) as usize) * m.dim;
            m.values.to_f32()[i..i + m.dim].to_vec()
        };
        let plain = describe(&img, Flips::None);
        let plain_mirror = describe(&mirror, Flips::None);
        let averaged = describe(&img, Flips::Horizontal);
        let averaged_mirror = describe(&mirror, Flips::Horizontal);
        let both = describe(&img, Flips::Both);
        let both_upside = describe(&upside, Flips::Both);
        let mut differs = false;
        for y in 0..29 {
            for x in 0..37 {
                // Two passes add the same two images in either order: exactly equal.
                assert_eq!(at(&averaged, x, y), at(&averaged_mirror, 36 - x, y), "at ({x}, {y})");
                // Four passes add the same four in another order: equal to rounding.
                for (a, b) in at(&both, x, y).iter().zip(at(&both_upside, x, 28 - y)) {
                    assert!((a - b).abs() < 1e-5, "at ({x}, {y}): {a} against {b}");
                }
                for m in [&averaged, &both] {
                    let norm: f32 = at(m, x, y).iter().map(|v| v * v).sum::<f32>().sqrt();
                    assert!((norm - 1.0).abs() < 1e-5, "|d| = {norm} at ({x}, {y})");
                }
                let (p, q) = (at(&plain, x, y), at(&plain_mirror, 36 - x, y));
                differs |= p.iter().zip(&q).any(|(a, b)| (a - b).abs() > 1e-4);
            }
        }
        assert!(differs, "an untrained network is not flip-equivariant by itself, so the test means something");
        assert_eq!(Flips::None.passes().len(), 1);
        assert_eq!(Flips::Both.passes().len(), 4);
    }
}
