//! Model operators: build a descriptor network (`model.fcn`), apply one to frames
//! (`model.describe`), and join several networks' descriptor images (`model.ensemble`); `resume` keeps a
//! description's progress for `--resume`.

pub mod describe;
pub mod ensemble;
pub mod fcn;
pub mod resume;
