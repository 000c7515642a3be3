//! Training: the `train.fit` operator (see [`fit`]) and its resumable state.

pub mod fit;
pub mod state;
