# An ablation of the training signal, one factor at a time around the defaults of
# graphs/ablation-flow.yaml (1500 match candidates, 60 non-matches per match, margin 0.5,
# random flips): fewer / more matches, fewer / more non-matches, a smaller / larger margin,
# hard-negative averaging, and no flip augmentation. `zip` varies its lists together, so
# each variant changes one thing (variant v000 is the baseline).
#   descry sweep graphs/ablation-sampling.yaml --dry-run    # the variants, and what the cache holds
#   descry sweep graphs/ablation-sampling.yaml              # run them (each variant three times)
# Rendering, flow and the test data are shared through the node cache: only sampling and
# training run per variant.
version: 1
name: ablation-sampling
seed: 4
vars:
  size: [96, 72]
sweep:
  zip:
    - sample.params.matches:         [1500, 500,  4000, 1500, 1500, 1500, 1500, 1500, 1500]
      sample.params.non_matches:     [60,   60,   60,   15,   150,  60,   60,   60,   60]
      loss.params.margin:            [0.5,  0.5,  0.5,  0.5,  0.5,  0.25, 1.0,  0.5,  0.5]
      loss.params.hard_negatives:    [false, false, false, false, false, false, false, true, false]
      sample.params.flip_horizontal: [0.5,  0.5,  0.5,  0.5,  0.5,  0.5,  0.5,  0.5,  0.0]
      sample.params.flip_vertical:   [0.5,  0.5,  0.5,  0.5,  0.5,  0.5,  0.5,  0.5,  0.0]
  # Each setting trained three times (new samples, initial weights, batch order) on the
  # same videos and evaluation pairs: the tables give mean ± std over the three.
  seeds: {values: [1, 2, 3], nodes: [sample, fcn, train]}
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: 16, light_variation: 1.0, antialias: 2}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: video.masks}
  sample:
    op: sample.pairs
    in: {frames: video.frames, masks: video.masks, flow: flow.flow, valid: flow.valid}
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
