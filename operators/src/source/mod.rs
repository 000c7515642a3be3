//! Sources: operators that bring frames into a graph.

pub mod dataset;
pub mod images;
pub mod render;
pub mod video;
