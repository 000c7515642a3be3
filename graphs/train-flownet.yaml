# Trains descry's own FlowNetS-style flow network on rendered frame pairs with exact flow:
# three objects in front of three backgrounds, random trajectories, strongly varying light.
# The held-out video pairs an object with a background it was never trained on, with a new
# trajectory; epe.json in the train node's folder has its endpoint error (px, on the object)
# before and after training.
#   descry run graphs/train-flownet.yaml --out runs/flownet
# Then any graph takes its flow in place of Farnebäck's:
#   --set flow.op=flow.flownet --set 'flow.params={weights: ../runs/flownet/nodes/train/flownet.safetensors}'
version: 1
name: train-flownet
seed: 6
vars:
  size: [128, 96]
  frames: 24
nodes:
  drill_office:   {op: source.render, params: {object: drill,  background: office,  size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 21}}
  drill_plain:    {op: source.render, params: {object: drill,  background: plain,   size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 22}}
  figure_clutter: {op: source.render, params: {object: figure, background: clutter, size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 23}}
  figure_plain:   {op: source.render, params: {object: figure, background: plain,   size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 24}}
  sphere_office:  {op: source.render, params: {object: sphere, background: office,  size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 25}}
  sphere_clutter: {op: source.render, params: {object: sphere, background: clutter, size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 26}}
  held_out:       {op: source.render, params: {object: figure, background: office,  size: "${vars.size}", frames: 12, light_variation: 1.0, seed: 98}}
  train:
    op: train.flownet
    in:
      frames: [drill_office.frames, drill_plain.frames, figure_clutter.frames, figure_plain.frames, sphere_office.frames, sphere_clutter.frames]
      flow: [drill_office.flow, drill_plain.flow, figure_clutter.flow, figure_plain.flow, sphere_office.flow, sphere_clutter.flow]
      valid: [drill_office.valid, drill_plain.valid, figure_clutter.valid, figure_plain.valid, sphere_office.valid, sphere_clutter.valid]
      masks: [drill_office.masks, drill_plain.masks, figure_clutter.masks, figure_plain.masks, sphere_office.masks, sphere_clutter.masks]
      test_frames: held_out.frames
      test_flow: held_out.flow
      test_valid: held_out.valid
      test_masks: held_out.masks
    params: {epochs: 8, batch: 4, lr: 1.0e-3}
