//! Sampling of training pixel pairs from flow: the `sample.pairs` operator, the random
//! backgrounds it can paint behind the object and its photometric augmentation.

pub mod backgrounds;
pub mod pairs;
pub mod photometric;
