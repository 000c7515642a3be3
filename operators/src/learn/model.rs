//! The `model` value: a descriptor network with its architecture, shared between nodes.

use std::sync::Mutex;

use burn::prelude::*;
use descry_graph::value::{PortValue, TypedValue, ValueType};
use serde::{Deserialize, Serialize};

use super::fcn::{images_to_tensor, Encoder, Fcn};
use crate::types::DescriptorMap;

/// The architecture of a descriptor network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Architecture {
    /// Encoder.
    pub encoder: Encoder,
    /// Descriptor channels.
    pub dim: usize,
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
    /// Descriptors of `images` (all of one size), in inference mode, `batch` at a time, on `device`.
    pub fn describe(
        &self,
        images: &[&image::RgbImage],
        batch: usize,
        device: &Device,
    ) -> Result<Vec<DescriptorMap>, String> {
        let net = self.net.lock().unwrap_or_else(|e| e.into_inner()).valid().to_device(device);
        let mut out = Vec::with_capacity(images.len());
        for chunk in images.chunks(batch.max(1)) {
            let desc = net.forward(images_to_tensor(chunk, device));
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
                    data: data[k * plane..(k + 1) * plane].to_vec(),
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
