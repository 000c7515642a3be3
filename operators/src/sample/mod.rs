//! Sampling of training pixel pairs from flow: the `sample.pairs` operator.

pub mod pairs;
