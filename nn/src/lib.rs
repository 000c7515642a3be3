//! descry's networks on burn 0.22 (backend `flex` by default): the fully convolutional
//! descriptor network ([`fcn`]) and the trained descriptor model ([`model`]), a
//! DeepLab-v3+-style object segmenter ([`deeplab`]), a FlowNetC-style flow network with its
//! multi-scale endpoint-error loss ([`flownet`]), the pixelwise contrastive loss ([`loss`]),
//! Adam/AdamW with a fused CPU update ([`adam`]), convolutions and batch norms that are fast
//! on `flex` ([`conv`] over [`im2col`], [`norm`]), pretrained ImageNet encoders
//! ([`pretrained`]), SafeTensors checkpoints ([`checkpoint`]), ONNX export of the
//! descriptor network ([`export`]) and, with the `tch` feature,
//! libtorch's native kernels ([`libtorch`]).
//!
//! This crate knows nothing of graphs or operators: it takes images and pixel indices and
//! gives tensors, weights and plain descriptor arrays; `descry-operators` adapts it.

pub mod adam;
pub mod backend;
pub mod checkpoint;
// burn 0.22 marks its libtorch backend deprecated; `conv` names it in the `tch` build.
#[cfg_attr(feature = "tch", allow(deprecated))]
pub mod conv;
pub mod deeplab;
pub mod export;
pub mod fcn;
pub mod flownet;
pub mod im2col;
pub mod layers;
#[cfg(feature = "tch")]
#[allow(deprecated)]
pub mod libtorch;
pub mod loss;
pub mod mobilenet;
pub mod model;
// Same as `conv`.
#[cfg_attr(feature = "tch", allow(deprecated))]
pub mod norm;
pub mod pretrained;
pub mod resnet;

/// Helpers shared by the learning modules' tests.
#[cfg(test)]
pub(crate) mod testing {
    /// Asserts that `a` equals `b` to 1e-4 of `b`'s largest magnitude.
    pub fn close(a: &[f32], b: &[f32], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst <= 1e-4 * scale, "{what}: worst difference {worst} (scale {scale})");
    }
}
