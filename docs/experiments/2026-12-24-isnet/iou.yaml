# IS-Net (scripts/fetch-isnet.sh) against descry's exact masks: two objects in front of each
# of the three built-in backgrounds, 8 frames of 320x240 each; every segment node writes
# iou.json. `vars.model` and `vars.input` pick the converted model and its input size,
# `vars.threshold` the score above which a pixel is the object.
#   descry run docs/experiments/2026-12-24-isnet/iou.yaml
#   descry run docs/experiments/2026-12-24-isnet/iou.yaml --set vars.model=../../../data/models/isnet-1024.onnx --set "vars.input=[1024, 1024]"
version: 1
name: isnet-iou
vars:
  model: ../../../data/models/isnet-320.onnx
  input: [320, 320]
  # Foreground where IS-Net's score exceeds this.
  threshold: 0.5
nodes:
  drill_office: {op: source.render, params: {object: drill, background: office, size: [320, 240], frames: 8, seed: 21}}
  drill_clutter: {op: source.render, params: {object: drill, background: clutter, size: [320, 240], frames: 8, seed: 21}}
  drill_plain: {op: source.render, params: {object: drill, background: plain, size: [320, 240], frames: 8, seed: 21}}
  figure_office: {op: source.render, params: {object: figure, background: office, size: [320, 240], frames: 8, seed: 22}}
  figure_clutter: {op: source.render, params: {object: figure, background: clutter, size: [320, 240], frames: 8, seed: 22}}
  figure_plain: {op: source.render, params: {object: figure, background: plain, size: [320, 240], frames: 8, seed: 22}}
  seg_drill_office: {op: segment.onnx, in: {frames: drill_office.frames, truth: drill_office.masks}, params: {model: "${vars.model}", input_size: "${vars.input}", mean: [128, 128, 128], std: [256, 256, 256], threshold: "${vars.threshold}"}}
  seg_drill_clutter: {op: segment.onnx, in: {frames: drill_clutter.frames, truth: drill_clutter.masks}, params: {model: "${vars.model}", input_size: "${vars.input}", mean: [128, 128, 128], std: [256, 256, 256], threshold: "${vars.threshold}"}}
  seg_drill_plain: {op: segment.onnx, in: {frames: drill_plain.frames, truth: drill_plain.masks}, params: {model: "${vars.model}", input_size: "${vars.input}", mean: [128, 128, 128], std: [256, 256, 256], threshold: "${vars.threshold}"}}
  seg_figure_office: {op: segment.onnx, in: {frames: figure_office.frames, truth: figure_office.masks}, params: {model: "${vars.model}", input_size: "${vars.input}", mean: [128, 128, 128], std: [256, 256, 256], threshold: "${vars.threshold}"}}
  seg_figure_clutter: {op: segment.onnx, in: {frames: figure_clutter.frames, truth: figure_clutter.masks}, params: {model: "${vars.model}", input_size: "${vars.input}", mean: [128, 128, 128], std: [256, 256, 256], threshold: "${vars.threshold}"}}
  seg_figure_plain: {op: segment.onnx, in: {frames: figure_plain.frames, truth: figure_plain.masks}, params: {model: "${vars.model}", input_size: "${vars.input}", mean: [128, 128, 128], std: [256, 256, 256], threshold: "${vars.threshold}"}}
