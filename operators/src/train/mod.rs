//! Training: the `train.fit` operator (see [`fit`]) and its resumable state, and
//! `train.deeplab`, which trains the segmenter `segment.deeplab` uses (see [`deeplab`]).

pub mod deeplab;
pub mod fit;
pub mod state;
