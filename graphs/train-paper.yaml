# The paper-size variant of graphs/train.yaml: 640×480 frames, ResNet-34, 10 epochs over a
# 120-frame video, 2500 matches and 120 non-matches per match, evaluation on two held-out
# 48-frame videos (same and other background). On 2 CPU cores (burn `flex`) a step of two pairs
# takes about 10 s (bench: 4.9 s per pair), so 600 steps take about 1 h 40 min; Ctrl-C and
# `descry run graphs/train-paper.yaml --resume RUN_DIR` split it into sittings.
#   descry run graphs/train-paper.yaml
version: 1
name: train-paper
seed: 1
vars:
  size: [640, 480]
  object: drill
nodes:
  video:
    op: source.render
    params: {object: "${vars.object}", background: office, size: "${vars.size}", frames: 120, light_variation: 1.0, antialias: 2}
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

  # Held-out evaluation: same object, new trajectories and lighting.
  test_same:
    op: source.render
    params: {object: "${vars.object}", background: office, size: "${vars.size}", frames: 48, light_variation: 1.0, antialias: 2, seed: 101}
  test_other:
    op: source.render
    params: {object: "${vars.object}", background: clutter, size: "${vars.size}", frames: 48, light_variation: 1.0, antialias: 2, seed: 102}
  truth_same:
    op: truth.matches
    in: {coords: test_same.coords}
    params: {pairs: random, count: 40, queries: 1000}
  truth_other:
    op: truth.matches
    in: {coords: test_other.coords}
    params: {pairs: random, count: 40, queries: 1000}
  describe_same:
    op: model.describe
    in: {model: train.model, frames: test_same.frames}
  describe_other:
    op: model.describe
    in: {model: train.model, frames: test_other.frames}
  eval_same:
    op: eval.correspondence
    in: {descriptors: describe_same.descriptors, matches: truth_same.matches, masks: test_same.masks}
    params: {label: "ours, same background"}
  eval_other:
    op: eval.correspondence
    in: {descriptors: describe_other.descriptors, matches: truth_other.matches, masks: test_other.masks}
    params: {label: "ours, other background"}
