//! Frame-sequence transforms: operators from frames to frames.

pub mod resize;
pub mod select;
