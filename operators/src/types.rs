//! Value types of the vision domain that flow between operators.

use std::sync::Arc;

use descry_graph::value::{PortValue, TypedValue, ValueType};
use image::RgbImage;

/// One frame of a sequence: its index in the original source and its pixels.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Position in the source (file order, or frame number in a video).
    pub index: usize,
    /// The RGB image (shared: selecting frames never copies pixels).
    pub image: Arc<RgbImage>,
}

/// An ordered sequence of RGB frames that all have the same size.
#[derive(Clone, Debug)]
pub struct FrameSeq {
    /// The frames, in time order.
    pub frames: Vec<Frame>,
    /// Frames per second of the sequence, when known.
    pub fps: Option<f64>,
}

impl FrameSeq {
    /// Width and height of the frames (`(0, 0)` for an empty sequence).
    pub fn size(&self) -> (u32, u32) {
        self.frames
            .first()
            .map(|f| f.image.dimensions())
            .unwrap_or((0, 0))
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

impl PortValue for FrameSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let (w, h) = self.size();
        match self.fps {
            Some(fps) => format!("{} frames {w}×{h} at {fps} fps", self.len()),
            None => format!("{} frames {w}×{h}", self.len()),
        }
    }
}

impl TypedValue for FrameSeq {
    const TYPE: ValueType = ValueType {
        name: "frames",
        doc: "a sequence of RGB frames of one size",
    };
}
