//! Helpers for the operators' unit tests: synthetic frames and a way to run one operator.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use descry_graph::operator::{Inputs, Typed, TypedOperator};
use descry_graph::{NodeContext, OpError, Operator, ProgressHub, Value};

use crate::types::{Frame, FrameSeq};

/// `n` frames of a moving colour pattern.
pub fn synthetic_frames(n: usize, w: u32, h: u32, fps: Option<f64>) -> FrameSeq {
    let frames = (0..n)
        .map(|t| {
            let image = image::RgbImage::from_fn(w, h, |x, y| {
                image::Rgb([(x * 7 + t as u32 * 11) as u8, (y * 13) as u8, ((x + y) * 5) as u8])
            });
            Frame { index: t, image: Arc::new(image), split: None }
        })
        .collect();
    FrameSeq { frames, fps, info: Default::default() }
}

/// A temporary folder with `n` PNG frames named `000000.png` …
pub fn frames_folder(n: usize, w: u32, h: u32) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in synthetic_frames(n, w, h, None).frames {
        f.image.save(dir.path().join(format!("{:06}.png", f.index))).unwrap();
    }
    dir
}

/// Binds `params` and runs operator `T` on `inputs`; returns its first output.
pub fn run_op<T: TypedOperator>(params: &T::Params, inputs: Vec<Option<Value>>) -> Result<Value, OpError> {
    let op = Typed::<T>::new();
    let bound =
        op.bind(&serde_json::to_value(params).unwrap()).map_err(|issues| OpError::failed(format!("{issues:?}")))?;
    let spec = op.spec();
    let inputs = Inputs::new(&spec.inputs, inputs);
    let cancel = AtomicBool::new(false);
    let hub = ProgressHub::hidden();
    let artifacts = tempfile::tempdir().unwrap();
    let dir = PathBuf::from(".");
    let ctx = NodeContext::new("test", 1, &dir, artifacts.path().join("node"), &cancel, &hub);
    let mut outputs = bound.run(&inputs, &ctx)?;
    let first = spec.outputs[0].name.clone();
    Ok(outputs.take(&first).expect("operator produced its first output"))
}
