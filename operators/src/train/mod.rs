//! Training: the `train.fit` operator (see [`fit`]).

pub mod fit;
