# Does a better flow or a better segmenter give better descriptors? Flow × segmenter, with
# descry's own learned operators beside the classical ones, in one graph: the FlowNet flow
# network and the DeepLab segmenter are trained here (on twelve short rendered videos: the
# drill and the sphere with random textures in front of the office and plain backgrounds,
# as graphs/train-flownet.yaml), then the descriptor pipeline runs on a drill video in the
# clutter background — a background neither network saw — with Farnebäck or FlowNet flow
# and motion or DeepLab masks.
#   descry sweep graphs/ablation-learned.yaml --dry-run
#   descry sweep graphs/ablation-learned.yaml        # each variant three times
# Both networks train once (the first variant that needs each stores it in the node cache;
# the others load it). Columns: `eval fp_object` (false-positive percentile of the
# descriptors over the object of a held-out drill video; `--metric` picks another figure)
# and `eval_flow (EPE px)` (the flow's endpoint error on the object of the training video); each segment node writes iou.json (mask IoU against the truth).
version: 1
name: ablation-learned
seed: 9
vars:
  size: [128, 96]
  frames: 24
sweep:
  zip:
    - segment.op: [segment.motion, segment.deeplab]
      segment.in: [{frames: video.frames, truth: video.masks}, {frames: video.frames, truth: video.masks, weights: train_segmenter.weights}]
    - flow.op: [flow.farneback, flow.flownet]
      flow.in: [{frames: video.frames}, {frames: video.frames, weights: train_flow.weights}]
  # Each setting trained three times (new samples, initial weights, batch order) on the
  # same videos and evaluation pairs: the tables give mean ± std over the three.
  seeds: {values: [1, 2, 3], nodes: [sample, fcn, train]}
nodes:
  # Training videos of both networks (each with its own texture, drawn from its seed).
  drill_office_0: {op: source.render, params: {object: drill, background: office, size: "${vars.size}", frames: 12, rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 31}}
  drill_office_1: {op: source.render, params: {object: drill, background: office, size: "${vars.size}", frames: 12, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 32}}
  drill_office_2: {op: source.render, params: {object: drill, background: office, size: "${vars.size}", frames: 12, rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 33}}
  drill_plain_0: {op: source.render, params: {object: drill, background: plain, size: "${vars.size}", frames: 12, rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 34}}
  drill_plain_1: {op: source.render, params: {object: drill, background: plain, size: "${vars.size}", frames: 12, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 35}}
  drill_plain_2: {op: source.render, params: {object: drill, background: plain, size: "${vars.size}", frames: 12, rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 36}}
  sphere_office_0: {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: 12, rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 37}}
  sphere_office_1: {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: 12, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 38}}
  sphere_office_2: {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: 12, rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 39}}
  sphere_plain_0: {op: source.render, params: {object: sphere, background: plain, size: "${vars.size}", frames: 12, rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 40}}
  sphere_plain_1: {op: source.render, params: {object: sphere, background: plain, size: "${vars.size}", frames: 12, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 41}}
  sphere_plain_2: {op: source.render, params: {object: sphere, background: plain, size: "${vars.size}", frames: 12, rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 42}}
  train_flow:
    op: train.flownet
    in:
      frames: [drill_office_0.frames, drill_office_1.frames, drill_office_2.frames, drill_plain_0.frames, drill_plain_1.frames, drill_plain_2.frames, sphere_office_0.frames, sphere_office_1.frames, sphere_office_2.frames, sphere_plain_0.frames, sphere_plain_1.frames, sphere_plain_2.frames]
      flow: [drill_office_0.flow, drill_office_1.flow, drill_office_2.flow, drill_plain_0.flow, drill_plain_1.flow, drill_plain_2.flow, sphere_office_0.flow, sphere_office_1.flow, sphere_office_2.flow, sphere_plain_0.flow, sphere_plain_1.flow, sphere_plain_2.flow]
      valid: [drill_office_0.valid, drill_office_1.valid, drill_office_2.valid, drill_plain_0.valid, drill_plain_1.valid, drill_plain_2.valid, sphere_office_0.valid, sphere_office_1.valid, sphere_office_2.valid, sphere_plain_0.valid, sphere_plain_1.valid, sphere_plain_2.valid]
      masks: [drill_office_0.masks, drill_office_1.masks, drill_office_2.masks, drill_plain_0.masks, drill_plain_1.masks, drill_plain_2.masks, sphere_office_0.masks, sphere_office_1.masks, sphere_office_2.masks, sphere_plain_0.masks, sphere_plain_1.masks, sphere_plain_2.masks]
    params: {epochs: 30, batch: 4, lr: 1.0e-3}
  train_segmenter:
    op: train.deeplab
    in:
      frames: [drill_office_0.frames, drill_office_1.frames, drill_office_2.frames, drill_plain_0.frames, drill_plain_1.frames, drill_plain_2.frames, sphere_office_0.frames, sphere_office_1.frames, sphere_office_2.frames, sphere_plain_0.frames, sphere_plain_1.frames, sphere_plain_2.frames]
      masks: [drill_office_0.masks, drill_office_1.masks, drill_office_2.masks, drill_plain_0.masks, drill_plain_1.masks, drill_plain_2.masks, sphere_office_0.masks, sphere_office_1.masks, sphere_office_2.masks, sphere_plain_0.masks, sphere_plain_1.masks, sphere_plain_2.masks]
    params: {epochs: 6, batch: 4, lr: 1.0e-3}

  # The descriptor pipeline, on a background neither network was trained on.
  video:
    op: source.render
    params: {object: drill, background: clutter, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 6.0, light_variation: 1.0, antialias: 2, seed: 41}
  segment:
    op: segment.motion
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.farneback
    in: {frames: video.frames}
  eval_flow:
    op: eval.flow
    in: {flow: flow.flow, truth: video.flow, valid: video.valid, masks: video.masks}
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
    params: {object: drill, background: clutter, size: "${vars.size}", frames: 12, rotation_speed: 6.0, light_variation: 1.0, antialias: 2, seed: 77}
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
