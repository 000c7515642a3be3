//! MobileNetV2 encoder (inverted residual blocks with depthwise convolutions and ReLU6),
//! returning the features at strides 2, 4, 8, 16 and 32 (the last after the 1×1 conv to
//! 1280 channels, as in torchvision's `features`).

use burn::module::Module;
use burn::prelude::*;

use super::layers::{relu6, ConvBn};

/// (expansion t, channels c, repeats n, first stride s), as in the MobileNetV2 paper.
pub(crate) const SETTINGS: [(usize, usize, usize, usize); 7] =
    [(1, 16, 1, 1), (6, 24, 2, 2), (6, 32, 3, 2), (6, 64, 4, 2), (6, 96, 3, 1), (6, 160, 3, 2), (6, 320, 1, 1)];

/// Channels of the features at strides 2, 4, 8, 16, 32.
pub const FEATURES: [usize; 5] = [16, 24, 32, 96, 1280];

/// Blocks after which the stride-2, 4, 8 and 16 features are taken (0-based).
pub(crate) const TAPS: [usize; 4] = [0, 2, 5, 12];

/// Inverted residual: optional 1×1 expansion (ReLU6), 3×3 depthwise (ReLU6), 1×1 linear
/// projection; a residual connection when input and output shapes agree.
#[derive(Module, Debug)]
pub struct InvertedResidual {
    expand: Option<ConvBn>,
    depthwise: ConvBn,
    project: ConvBn,
}

impl InvertedResidual {
    fn new(cin: usize, cout: usize, stride: usize, t: usize, device: &Device) -> Self {
        let hidden = cin * t;
        InvertedResidual {
            expand: (t != 1).then(|| ConvBn::new(cin, hidden, 1, 1, device)),
            depthwise: ConvBn::grouped(hidden, hidden, 3, stride, hidden, device),
            project: ConvBn::new(hidden, cout, 1, 1, device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = match &self.expand {
            Some(e) => relu6(e.forward(x.clone())),
            None => x.clone(),
        };
        let y = self.project.forward(relu6(self.depthwise.forward(y)));
        if y.dims() == x.dims() {
            y + x
        } else {
            y
        }
    }
}

/// The MobileNetV2 encoder.
#[derive(Module, Debug)]
pub struct MobileNetV2 {
    stem: ConvBn,
    blocks: Vec<InvertedResidual>,
    last: ConvBn,
}

impl MobileNetV2 {
    /// A randomly initialised encoder (width multiplier 1).
    pub fn new(device: &Device) -> Self {
        let mut blocks = Vec::new();
        let mut cin = 32;
        for &(t, c, n, s) in &SETTINGS {
            for i in 0..n {
                blocks.push(InvertedResidual::new(cin, c, if i == 0 { s } else { 1 }, t, device));
                cin = c;
            }
        }
        MobileNetV2 { stem: ConvBn::new(3, 32, 3, 2, device), blocks, last: ConvBn::new(320, 1280, 1, 1, device) }
    }

    /// Features at strides 2, 4, 8, 16, 32 of `x` (size a multiple of 32).
    pub fn forward(&self, x: Tensor<4>) -> [Tensor<4>; 5] {
        let mut y = relu6(self.stem.forward(x));
        let mut taps = Vec::with_capacity(4);
        for (i, block) in self.blocks.iter().enumerate() {
            y = block.forward(y);
            if TAPS.contains(&i) {
                taps.push(y.clone());
            }
        }
        let s32 = relu6(self.last.forward(y));
        let [s2, s4, s8, s16]: [Tensor<4>; 4] = taps.try_into().unwrap_or_else(|_| unreachable!("four taps"));
        [s2, s4, s8, s16, s32]
    }
}
