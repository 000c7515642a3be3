//! Learning on burn 0.22 (backend `flex` by default): the fully convolutional descriptor
//! network ([`fcn`]) and the pixelwise contrastive loss ([`loss`]).

pub mod checkpoint;
pub mod fcn;
pub mod loss;
pub mod model;
