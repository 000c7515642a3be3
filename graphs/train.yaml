# The paper's pipeline, small enough for a 2-core CPU: render a video of the drill, segment
# it, compute Farnebäck flow on the masked frames, sample matches and non-matches from the
# flow, and train a ResNet-34 FCN with the pixelwise contrastive loss; then describe the
# frames with the trained network and write the descriptor images.
#   descry run graphs/train.yaml
# Swap any operator by editing its `op:` line (flow.dis, segment.motion, …) or with --set.
version: 1
name: train
seed: 1
vars:
  size: [160, 120]
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: 24, light_variation: 1.0, antialias: 2}
  segment:
    op: segment.truth
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: segment.masks}
    params: {masked: true, fb_check: true}
  sample:
    op: sample.pairs
    in: {frames: video.frames, masks: segment.masks, flow: flow.flow, valid: flow.valid}
    params: {matches: 2500, non_matches: 120}
  fcn:
    op: model.fcn
    params: {encoder: resnet34, dim: 16}
  loss:
    op: loss.contrastive
    params: {margin: 0.5}
  train:
    op: train.fit
    in: {model: fcn.model, samples: sample.samples, loss: loss.loss}
    params: {epochs: 10, batch: 2, lr: 1.0e-4}
  describe:
    op: model.describe
    in: {model: train.model, frames: video.frames}
  write:
    op: io.write_descriptors
    in: {descriptors: describe.descriptors}
