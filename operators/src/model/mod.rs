//! Model operators: build a descriptor network (`model.fcn`), apply one to frames
//! (`model.describe`), and join several networks' descriptor images (`model.ensemble`); `resume` keeps a
//! description's progress for `--resume`; `value` is the network as a graph value.

pub mod describe;
pub mod ensemble;
pub mod fcn;
pub mod resume;
pub mod value;
