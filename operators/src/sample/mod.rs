//! Sampling of training pixel pairs from flow: the `sample.pairs` operator and the
//! random backgrounds it can paint behind the object.

pub mod backgrounds;
pub mod pairs;
