# Trains descry's own FlowNetC-style flow network on rendered frame pairs with exact flow —
# two objects in front of two backgrounds, random trajectories at three speeds, strongly
# varying light — and compares it with the classical flow operators on a held-out video
# whose object (figure), background (clutter) and trajectory were never trained on.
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
  frames: 24
nodes:
  drill_office_a:  {op: source.render, params: {object: drill,  background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 8.0,  translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 21}}
  drill_office_b:  {op: source.render, params: {object: drill,  background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 4.0,  translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 27}}
  drill_plain:     {op: source.render, params: {object: drill,  background: plain,  size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 22}}
  sphere_office:   {op: source.render, params: {object: sphere, background: office, size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 12.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 25}}
  sphere_plain_a:  {op: source.render, params: {object: sphere, background: plain,  size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 8.0,  translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 26}}
  sphere_plain_b:  {op: source.render, params: {object: sphere, background: plain,  size: "${vars.size}", frames: "${vars.frames}", rotation_speed: 4.0,  translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 28}}
  held_out:        {op: source.render, params: {object: figure, background: clutter, size: "${vars.size}", frames: 16, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 98}}
  train:
    op: train.flownet
    in:
      frames: [drill_office_a.frames, drill_office_b.frames, drill_plain.frames, sphere_office.frames, sphere_plain_a.frames, sphere_plain_b.frames]
      flow: [drill_office_a.flow, drill_office_b.flow, drill_plain.flow, sphere_office.flow, sphere_plain_a.flow, sphere_plain_b.flow]
      valid: [drill_office_a.valid, drill_office_b.valid, drill_plain.valid, sphere_office.valid, sphere_plain_a.valid, sphere_plain_b.valid]
      masks: [drill_office_a.masks, drill_office_b.masks, drill_plain.masks, sphere_office.masks, sphere_plain_a.masks, sphere_plain_b.masks]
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
