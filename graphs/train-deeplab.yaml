# Trains descry's own DeepLab-style segmenter (ResNet-18 + ASPP + v3+ decoder) on rendered
# videos with exact masks: three objects in front of three backgrounds with random
# trajectories and strongly varying light. The held-out video pairs an object with a
# background it was never trained on, with a new trajectory; iou.json in the train node's
# folder has its mean IoU before and after training.
#   descry run graphs/train-deeplab.yaml --out runs/deeplab
# Then any graph segments with it in place of segment.truth / segment.motion:
#   --set segment.op=segment.deeplab --set 'segment.params={weights: ../runs/deeplab/nodes/train/segmenter.safetensors}'
version: 1
name: train-deeplab
seed: 5
vars:
  size: [128, 96]
  frames: 24
nodes:
  drill_office:  {op: source.render, params: {object: drill,  background: office,  size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 11}}
  drill_plain:   {op: source.render, params: {object: drill,  background: plain,   size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 12}}
  figure_clutter: {op: source.render, params: {object: figure, background: clutter, size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 13}}
  figure_plain:  {op: source.render, params: {object: figure, background: plain,   size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 14}}
  sphere_office: {op: source.render, params: {object: sphere, background: office,  size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 15}}
  sphere_clutter: {op: source.render, params: {object: sphere, background: clutter, size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, seed: 16}}
  held_out:      {op: source.render, params: {object: figure, background: office,  size: "${vars.size}", frames: 12, light_variation: 1.0, seed: 99}}
  train:
    op: train.deeplab
    in:
      frames: [drill_office.frames, drill_plain.frames, figure_clutter.frames, figure_plain.frames, sphere_office.frames, sphere_clutter.frames]
      masks: [drill_office.masks, drill_plain.masks, figure_clutter.masks, figure_plain.masks, sphere_office.masks, sphere_clutter.masks]
      test_frames: held_out.frames
      test_masks: held_out.masks
    params: {epochs: 6, batch: 4, lr: 1.0e-3}
