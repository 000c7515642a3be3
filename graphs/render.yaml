# Render a short video with exact ground truth, write it as a dataset folder, and compute
# ground-truth correspondences between random frame pairs.
#   descry run graphs/render.yaml
#   descry run graphs/render.yaml --set video.params.object=figure --set video.params.background=clutter
version: 1
name: render
seed: 1
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: [160, 120], frames: 20, light_variation: 1.0, antialias: 2}
  dataset:
    op: io.write_dataset
    in: {frames: video.frames, masks: video.masks, coords: video.coords, flow: video.flow, valid: video.valid}
  truth:
    op: truth.matches
    in: {coords: video.coords}
    params: {pairs: random, count: 10, queries: 500}
  preview:
    op: io.write_images
    in: {frames: video.frames}
