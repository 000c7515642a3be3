# Which segmentation trains the best descriptors? The masks decide where matches and
# non-matches are drawn: exact ground truth, ground truth grown by 4 px (a sloppy
# segmenter that bleeds into the background), and segment.motion (background subtraction +
# flow, no model) — all on the same video. segment.onnx (a DeepLab-style ONNX model, see
# docs/operators.md) and the segment.colour plugin plug in the same way (`--set segment.op=…`).
#   descry sweep graphs/ablation-segmenter.yaml --dry-run
#   descry sweep graphs/ablation-segmenter.yaml              # each variant three times
# Each segment node also writes iou.json (mask IoU against the ground truth).
version: 1
name: ablation-segmenter
seed: 4
vars:
  size: [96, 72]
sweep:
  zip:
    - segment.op: [segment.truth, segment.truth, segment.motion]
      segment.params: [{margin: 0}, {margin: 4}, {}]
  # Each setting trained three times (new samples, initial weights, batch order) on the
  # same videos and evaluation pairs: the tables give mean ± std over the three.
  seeds: {values: [1, 2, 3], nodes: [sample, fcn, train]}
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: 16, light_variation: 1.0, antialias: 2}
  segment:
    op: segment.truth
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: segment.masks}
  sample:
    op: sample.pairs
    in: {frames: video.frames, masks: segment.masks, flow: flow.flow, valid: flow.valid}
    params: {matches: 1500, non_matches: 60}
  fcn:
    op: model.fcn
    params: {encoder: resnet18, dim: 16}
  loss:
    op: loss.contrastive
  train:
    op: train.fit
    in: {model: fcn.model, samples: sample.samples, loss: loss.loss}
    params: {epochs: 4, batch: 2, lr: 1.0e-3, keep_checkpoints: 1}
  test:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: 12, light_variation: 1.0, antialias: 2, seed: 77}
  truth:
    op: truth.matches
    in: {coords: test.coords}
    params: {pairs: random, count: 8, queries: 300}
  describe:
    op: model.describe
    in: {model: train.model, frames: test.frames}
  eval:
    op: eval.correspondence
    in: {descriptors: describe.descriptors, matches: truth.matches, masks: test.masks}
