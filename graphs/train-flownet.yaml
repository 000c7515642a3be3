# Trains descry's own FlowNetC-style flow network on rendered frame pairs with exact flow —
# twelve short videos of the drill and the sphere, each with its own texture (the render
# seed draws it), in front of the office and plain backgrounds, at three rotation speeds
# under strongly varying light — and compares it with the classical flow operators on a
# held-out video whose object (figure), background (clutter), texture and trajectory were
# never trained on.
#   descry run graphs/train-flownet.yaml --out runs/flownet
# Each eval_* node's metrics.json has the endpoint error (px) over valid pixels and on the
# object; the train node's epe.json has the held-out object EPE before and after training.
# The trained network is the train node's `weights` output (wire it to flow.flownet's
# `weights` input in the same graph), also written as nodes/train/flownet.safetensors for
# other graphs:
#   --set flow.op=flow.flownet --set 'flow.params={weights: ../runs/flownet/nodes/train/flownet.safetensors}'
version: 1
name: train-flownet
seed: 6
vars:
  size: [128, 96]
  frames: 12
nodes:
  drill_office_0: {op: source.render, params: {object: drill, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 21}}
  drill_office_1: {op: source.render, params: {object: drill, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 22}}
  drill_office_2: {op: source.render, params: {object: drill, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 23}}
  drill_plain_0: {op: source.render, params: {object: drill, background: plain, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 24}}
  drill_plain_1: {op: source.render, params: {object: drill, background: plain, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 25}}
  drill_plain_2: {op: source.render, params: {object: drill, background: plain, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 26}}
  sphere_office_0: {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 27}}
  sphere_office_1: {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 28}}
  sphere_office_2: {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 29}}
  sphere_plain_0: {op: source.render, params: {object: sphere, background: plain, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 4.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 30}}
  sphere_plain_1: {op: source.render, params: {object: sphere, background: plain, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 31}}
  sphere_plain_2: {op: source.render, params: {object: sphere, background: plain, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 32}}
  held_out: {op: source.render, params: {object: figure, background: clutter, size: "${vars.size}", frames: 16, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 98}}
  train:
    op: train.flownet
    in:
      frames: [drill_office_0.frames, drill_office_1.frames, drill_office_2.frames, drill_plain_0.frames, drill_plain_1.frames, drill_plain_2.frames, sphere_office_0.frames, sphere_office_1.frames, sphere_office_2.frames, sphere_plain_0.frames, sphere_plain_1.frames, sphere_plain_2.frames]
      flow: [drill_office_0.flow, drill_office_1.flow, drill_office_2.flow, drill_plain_0.flow, drill_plain_1.flow, drill_plain_2.flow, sphere_office_0.flow, sphere_office_1.flow, sphere_office_2.flow, sphere_plain_0.flow, sphere_plain_1.flow, sphere_plain_2.flow]
      valid: [drill_office_0.valid, drill_office_1.valid, drill_office_2.valid, drill_plain_0.valid, drill_plain_1.valid, drill_plain_2.valid, sphere_office_0.valid, sphere_office_1.valid, sphere_office_2.valid, sphere_plain_0.valid, sphere_plain_1.valid, sphere_plain_2.valid]
      masks: [drill_office_0.masks, drill_office_1.masks, drill_office_2.masks, drill_plain_0.masks, drill_plain_1.masks, drill_plain_2.masks, sphere_office_0.masks, sphere_office_1.masks, sphere_office_2.masks, sphere_plain_0.masks, sphere_plain_1.masks, sphere_plain_2.masks]
      test_frames: held_out.frames
      test_flow: held_out.flow
      test_valid: held_out.valid
      test_masks: held_out.masks
    params: {epochs: 30, batch: 4, lr: 1.0e-3}
  # The held-out video's flow by each method, scored against its exact flow.
  flownet:   {op: flow.flownet,   in: {frames: held_out.frames, weights: train.weights}}
  farneback: {op: flow.farneback, in: {frames: held_out.frames}}
  dis:       {op: flow.dis,       in: {frames: held_out.frames}}
  tvl1:      {op: flow.tvl1,      in: {frames: held_out.frames}}
  eval_flownet:   {op: eval.flow, in: {flow: flownet.flow,   truth: held_out.flow, valid: held_out.valid, masks: held_out.masks}}
  eval_farneback: {op: eval.flow, in: {flow: farneback.flow, truth: held_out.flow, valid: held_out.valid, masks: held_out.masks}}
  eval_dis:       {op: eval.flow, in: {flow: dis.flow,       truth: held_out.flow, valid: held_out.valid, masks: held_out.masks}}
  eval_tvl1:      {op: eval.flow, in: {flow: tvl1.flow,      truth: held_out.flow, valid: held_out.valid, masks: held_out.masks}}
