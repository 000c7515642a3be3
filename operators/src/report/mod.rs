//! Run-level results: operators that collect evaluations into tables and figures in the
//! run directory.

pub mod paper;
pub mod tables;
pub mod tracks;
