# The 10-second test clip: a rendered 50-frame 320x240 video of the figure in the office
# (seed 5, light variation 0.5), written as MP4 at 5 fps into data/clips/ (not committed).
#   descry run docs/experiments/2026-12-24-isnet/clip.yaml
#   descry run graphs/video.yaml --set vars.video=../data/clips/figure10s.mp4
version: 1
name: isnet-clip
nodes:
  video: {op: source.render, params: {object: figure, background: office, size: [320, 240], frames: 50, antialias: 1, seed: 5, light_variation: 0.5}}
  encode: {op: io.write_video, in: {frames: video.frames}, params: {path: ../../../data/clips/figure10s.mp4, fps: 5}}
