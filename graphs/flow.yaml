# Optical flow on a rendered video, the way the paper computes it: segment the object,
# then Farnebäck on the masked frames, with a forward–backward check.
#   descry run graphs/flow.yaml
# Try another flow method by editing one line (or from the command line):
#   descry run graphs/flow.yaml --set flow.op=flow.dis      # or flow.tvl1, flow.deepflow
# … or another segmenter:
#   descry run graphs/flow.yaml --set segment.op=segment.truth
# Read your own video instead of rendering one:
#   video: {op: source.video, params: {path: my.mp4, fps: 5, resize: [320, 240]}}
version: 1
name: flow
seed: 2
nodes:
  video:
    op: source.render
    params: {object: figure, background: clutter, size: [160, 120], frames: 30}
  segment:
    op: segment.motion
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: segment.masks}
    params: {masked: true, fb_check: true, fb_threshold: 1.0, write_flo: true}
  masks:
    op: io.write_masks
    in: {masks: segment.masks}
  valid:
    op: io.write_masks
    in: {masks: flow.valid}
