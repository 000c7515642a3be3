# IS-Net's masks of the 10-second clip's video (clip.yaml) against its exact masks, at
# 320x320 (with and without keeping only the largest component) and 512x512; each segment
# node logs its mean IoU.
#   descry run docs/experiments/2026-12-24-isnet/seg.yaml --threads 1
version: 1
name: isnet-seg
nodes:
  video: {op: source.render, params: {object: figure, background: office, size: [320, 240], frames: 50, antialias: 1, seed: 5, light_variation: 0.5}}
  s320:
    op: segment.onnx
    in: {frames: video.frames, truth: video.masks}
    params: {model: ../../../data/models/isnet-320.onnx, input_size: [320, 320], mean: [128, 128, 128], std: [256, 256, 256]}
  s320_all:
    op: segment.onnx
    in: {frames: video.frames, truth: video.masks}
    params: {model: ../../../data/models/isnet-320.onnx, input_size: [320, 320], mean: [128, 128, 128], std: [256, 256, 256], largest_component: false}
  s512:
    op: segment.onnx
    in: {frames: video.frames, truth: video.masks}
    params: {model: ../../../data/models/isnet-512.onnx, input_size: [512, 512], mean: [128, 128, 128], std: [256, 256, 256]}
  w320: {op: io.write_masks, in: {masks: s320.masks}}
  w512: {op: io.write_masks, in: {masks: s512.masks}}
