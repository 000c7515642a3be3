//! Sampling of training pixel pairs from flow: the `sample.pairs` operator, the random
//! backgrounds it can paint behind the object, its photometric augmentation and its
//! scale augmentation (a zoom of B).

pub mod backgrounds;
pub mod pairs;
pub mod photometric;
pub mod zoom;
