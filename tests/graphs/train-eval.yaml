# A tiny training run with a before/after evaluation on a held-out rendered video (test of
# tests/train_graph.rs: training must lower the loss and the false-positive percentile;
# the training scores the same held-out matches after every epoch).
version: 1
name: tiny-train-eval
seed: 3
vars:
  size: [64, 48]
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: 10, antialias: 2}
  sample:
    op: sample.pairs
    in: {frames: video.frames, masks: video.masks, flow: video.flow, valid: video.valid}
    params: {matches: 400, non_matches: 20}
  fcn:
    op: model.fcn
    params: {encoder: resnet18, dim: 8}
  loss:
    op: loss.contrastive
  train:
    op: train.fit
    in: {model: fcn.model, samples: sample.samples, loss: loss.loss,
         heldout_frames: test.frames, heldout_matches: truth.matches, heldout_masks: test.masks}
    params: {epochs: 4, batch: 2, lr: 1.0e-3}
  test:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: 16, seed: 99, antialias: 2}
  truth:
    op: truth.matches
    in: {coords: test.coords}
    params: {pairs: random, count: 8, queries: 300}
  before:
    op: model.describe
    in: {model: fcn.model, frames: test.frames}
  after:
    op: model.describe
    in: {model: train.model, frames: test.frames}
  eval_before:
    op: eval.correspondence
    in: {descriptors: before.descriptors, matches: truth.matches, masks: test.masks}
  eval_after:
    op: eval.correspondence
    in: {descriptors: after.descriptors, matches: truth.matches, masks: test.masks}
