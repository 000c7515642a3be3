# IS-Net's time a frame: 16 frames of the figure in the office at 320x240, at 512x512 and
# 320x320 (run alone: --only s512 with --threads 2, or both with --threads 1).
#   descry run docs/experiments/2026-12-24-isnet/speed.yaml --only s512 --threads 2 --no-cache
version: 1
name: isnet-speed
nodes:
  video: {op: source.render, params: {object: figure, background: office, size: [320, 240], frames: 16, seed: 22}}
  s512:
    op: segment.onnx
    in: {frames: video.frames, truth: video.masks}
    params: {model: ../../../data/models/isnet-512.onnx, input_size: [512, 512], mean: [128, 128, 128], std: [256, 256, 256]}
  s320:
    op: segment.onnx
    in: {frames: video.frames, truth: video.masks}
    params: {model: ../../../data/models/isnet-320.onnx, input_size: [320, 320], mean: [128, 128, 128], std: [256, 256, 256]}
