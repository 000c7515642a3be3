//! The `model` value: a descriptor network ([`descry_nn::model::DescriptorModel`]) as it
//! passes between nodes, its descriptor images as vision values, and its cache codec.

use std::ops::Deref;

use burn::prelude::Device;
use descry_graph::cache::{ByteReader, ByteWriter, CodecError, ValueCodec};
use descry_graph::value::{PortValue, TypedValue, Value, ValueType};

use crate::learn::model::{Architecture, DescriptorModel, Flips};
use crate::types::{DescriptorMap, DescriptorValues, Precision};

/// A descriptor network on a graph's wires (`model.fcn`, `train.fit` → `model.describe`).
pub struct ModelValue(pub DescriptorModel);

impl Deref for ModelValue {
    type Target = DescriptorModel;
    fn deref(&self) -> &DescriptorModel {
        &self.0
    }
}

impl ModelValue {
    /// A hash of the weights (FNV-1a over their SafeTensors bytes): tells apart two networks
    /// whose architecture and training steps agree.
    pub fn weights_hash(&self) -> Result<u64, String> {
        Ok(descry_graph::seed::fnv1a(&self.safetensors()?))
    }

    /// The descriptor images of `images` (see [`DescriptorModel::describe`]), stored at `precision`.
    pub fn describe_images(
        &self,
        images: &[&image::RgbImage],
        batch: usize,
        device: &Device,
        flips: Flips,
        scale: f32,
        precision: Precision,
    ) -> Result<Vec<DescriptorMap>, String> {
        Ok(self
            .describe(images, batch, device, flips, scale)?
            .into_iter()
            .map(|d| DescriptorMap {
                width: d.width,
                height: d.height,
                dim: d.dim,
                values: DescriptorValues::from_f32(d.values, precision),
            })
            .collect())
    }
}

impl PortValue for ModelValue {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        format!("{} FCN, {} channels, {} training steps", self.arch.encoder.name(), self.arch.dim, self.steps)
    }
}

impl TypedValue for ModelValue {
    const TYPE: ValueType = ValueType { name: "model", doc: "a dense descriptor network (architecture and weights)" };
}

/// Cache codec of [`ModelValue`]: architecture, training steps and the weights as
/// SafeTensors bytes (decoded onto `flex`; nodes move the network to their own device).
pub struct ModelCodec;

impl ValueCodec for ModelCodec {
    fn value_type(&self) -> ValueType {
        ModelValue::TYPE
    }

    fn version(&self) -> u32 {
        1
    }

    fn encode(&self, value: &Value, out: &mut ByteWriter) -> Result<(), CodecError> {
        let model = value.get::<ModelValue>().ok_or_else(|| CodecError("not a model".into()))?;
        let bytes = model.safetensors().map_err(CodecError)?;
        out.str(&serde_json::to_string(&model.arch).map_err(|e| CodecError(e.to_string()))?);
        out.usize(model.steps);
        out.bytes(&bytes);
        Ok(())
    }

    fn decode(&self, input: &mut ByteReader<'_>) -> Result<Value, CodecError> {
        let arch: Architecture =
            serde_json::from_str(&input.str()?).map_err(|e| CodecError(format!("architecture: {e}")))?;
        let steps = input.usize()?;
        let bytes = input.bytes()?.into_owned();
        let model = DescriptorModel::from_safetensors(arch, steps, bytes).map_err(CodecError)?;
        Ok(Value::new(ModelValue(model)))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    use burn::module::Module;

    use super::*;
    use crate::learn::fcn::{Decoder, Encoder};

    #[test]
    fn the_cache_codec_keeps_weights_and_batchnorm_state() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Plain, dim: 3 };
        let model = DescriptorModel { arch, net: Mutex::new(arch.network(&device, 5).valid()), steps: 7 };
        let value = Value::new(ModelValue(model));
        let mut w = ByteWriter::new();
        ModelCodec.encode(&value, &mut w).unwrap();
        let bytes = w.into_bytes();
        let back = ModelCodec.decode(&mut ByteReader::new(&bytes)).unwrap();
        let (a, b) = (value.get::<ModelValue>().unwrap(), back.get::<ModelValue>().unwrap());
        assert_eq!((b.arch, b.steps), (arch, 7));
        // The same weights and batch-norm statistics: the same SafeTensors bytes.
        assert_eq!(a.safetensors().unwrap(), b.safetensors().unwrap());
        let img = image::RgbImage::from_fn(16, 8, |x, y| image::Rgb([x as u8 * 16, y as u8 * 30, 7]));
        let float = a.describe_images(&[&img], 1, &device, Flips::None, 1.0, Precision::F32).unwrap();
        let half = a.describe_images(&[&img], 1, &device, Flips::None, 1.0, Precision::F16).unwrap();
        assert_eq!(half[0].values.memory() * 2, float[0].values.memory());
        for (h, f) in half[0].values.to_f32().iter().zip(float[0].values.to_f32().iter()) {
            assert!((h - f).abs() <= f.abs() / 2048.0 + 1e-7, "float16 {h} for float32 {f}");
        }
        assert!(ModelCodec.decode(&mut ByteReader::new(&bytes[..bytes.len() / 2])).is_err());
        assert_eq!(a.weights_hash().unwrap(), b.weights_hash().unwrap());
    }
}
