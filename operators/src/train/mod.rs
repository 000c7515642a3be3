//! Training: the `train.fit` operator (see [`fit`]) and its resumable state, and
//! `train.deeplab` and `train.flownet`, which train the networks of `segment.deeplab` and
//! `flow.flownet` (see [`deeplab`], [`flownet`]).

pub mod deeplab;
pub mod fit;
pub mod flownet;
pub mod state;
