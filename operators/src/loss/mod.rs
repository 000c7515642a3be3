//! Loss operators: `loss.contrastive` declares the loss a `train.fit` node minimises.

pub mod contrastive;
