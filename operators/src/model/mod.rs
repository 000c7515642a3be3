//! Model operators: build a descriptor network (`model.fcn`) and apply one to frames
//! (`model.describe`).

pub mod describe;
pub mod fcn;
