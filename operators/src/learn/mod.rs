//! Learning on burn 0.22 (backend `flex` by default): the fully convolutional descriptor
//! network ([`fcn`]), a DeepLab-v3+-style object segmenter ([`deeplab`]), a
//! FlowNetS-style flow network with its multi-scale endpoint-error loss ([`flownet`]), the pixelwise
//! contrastive loss ([`loss`]), Adam/AdamW with a fused CPU
//! update ([`adam`]), checkpoints and the `model` value.

pub mod adam;
pub mod backend;
pub mod checkpoint;
pub mod deeplab;
pub mod fcn;
pub mod flownet;
pub mod layers;
pub mod loss;
pub mod mobilenet;
pub mod model;
pub mod pretrained;
pub mod resnet;
