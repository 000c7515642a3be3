//! ResNet-18/34 encoder (torchvision layout: 7×7 stem, max-pool, four stages of basic
//! blocks), returning the features at strides 2, 4, 8, 16 and 32.

use burn::module::Module;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::PaddingConfig2d;
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::layers::ConvBn;

/// Stage widths.
const WIDTHS: [usize; 4] = [64, 128, 256, 512];

/// Channels of the features at strides 2, 4, 8, 16, 32.
pub const FEATURES: [usize; 5] = [64, 64, 128, 256, 512];

/// A residual basic block: two 3×3 conv-BN with a shortcut (1×1 conv-BN when the shape changes).
#[derive(Module, Debug)]
pub struct BasicBlock {
    a: ConvBn,
    b: ConvBn,
    shortcut: Option<ConvBn>,
}

impl BasicBlock {
    fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        BasicBlock {
            a: ConvBn::new(cin, cout, 3, stride, device),
            b: ConvBn::new(cout, cout, 3, 1, device),
            shortcut: (stride != 1 || cin != cout).then(|| ConvBn::new(cin, cout, 1, stride, device)),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.shortcut {
            Some(s) => s.forward(x.clone()),
            None => x.clone(),
        };
        relu(self.b.forward(relu(self.a.forward(x))) + identity)
    }
}

/// The ResNet encoder.
#[derive(Module, Debug)]
pub struct ResNet {
    stem: ConvBn,
    pool: MaxPool2d,
    stages: Vec<Vec<BasicBlock>>,
}

impl ResNet {
    /// A randomly initialised encoder with `blocks` basic blocks per stage.
    pub fn new(blocks: [usize; 4], device: &Device) -> Self {
        let mut stages = Vec::new();
        let mut cin = 64;
        for (s, (&n, &w)) in blocks.iter().zip(&WIDTHS).enumerate() {
            let stage = (0..n)
                .map(|j| BasicBlock::new(if j == 0 { cin } else { w }, w, if j == 0 && s > 0 { 2 } else { 1 }, device))
                .collect();
            stages.push(stage);
            cin = w;
        }
        ResNet {
            stem: ConvBn::new(3, 64, 7, 2, device),
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            stages,
        }
    }

    /// Features at strides 2, 4, 8, 16, 32 of `x` (size a multiple of 32).
    pub fn forward(&self, x: Tensor<4>) -> [Tensor<4>; 5] {
        let s2 = relu(self.stem.forward(x));
        let mut y = self.pool.forward(s2.clone());
        let mut out = Vec::with_capacity(4);
        for stage in &self.stages {
            for block in stage {
                y = block.forward(y);
            }
            out.push(y.clone());
        }
        let [s4, s8, s16, s32]: [Tensor<4>; 4] = out.try_into().unwrap_or_else(|_| unreachable!("four stages"));
        [s2, s4, s8, s16, s32]
    }
}
