//! Writers: operators that put results on disk.

pub mod write_dataset;
pub mod write_images;
