# An ablation from one graph file: which optical flow trains the best descriptors?
# `descry sweep` runs one variant per entry of `sweep:` (each a normal run directory under
# runs/ablation-flow-sweep/), skips finished variants when run again, and writes
# results.md / results.csv comparing the variants' held-out figures (the false-positive
# percentile over the object by default, `--metric` picks another), each over three seeds.
#   descry sweep graphs/ablation-flow.yaml --dry-run     # list the variants
#   descry sweep graphs/ablation-flow.yaml               # run them (each setting three times)
# The fourth variant is an operator plugin: dense Lucas–Kanade in NumPy
# (plugins/examples/python/flow_lk.py, needs python3 and numpy: scripts/setup.sh installs them).
# Variants share the node cache: the renders and ground truth are computed once, and running
# the sweep again with a downstream change (say --set eval.params.queries=500) reruns only
# what that change touches.
# `descry run graphs/ablation-flow.yaml` runs it once, as written (Farnebäck).
version: 1
name: ablation-flow
seed: 4
vars:
  size: [96, 72]
plugins:
  - {exec: [python3, ../plugins/examples/python/flow_lk.py], timeout: 300}
sweep:
  grid:
    flow.op: [flow.farneback, flow.dis, flow.tvl1, flow.lk_numpy]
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
