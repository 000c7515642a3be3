# Camera imperfections and what they do to the classical parts of the pipeline: a clean
# drill render, degraded by frames.degrade (lens blur, shot and read noise, JPEG), then
# Farnebäck flow scored against the exact flow (eval.flow: endpoint error over the valid
# pixels and on the object) and dense SIFT on the paper's Test 1 pairs (consecutive
# held-out frames, eval.correspondence). Ground truth comes from the clean render: the
# degradation moves no pixel. A few seconds at 160x120.
#   descry run graphs/degrade.yaml --set vars.read_noise=5.0
#   descry sweep graphs/degrade.yaml --sweep "vars.read_noise=[0.0, 2.0, 5.0, 10.0, 20.0]"
#   descry sweep graphs/degrade.yaml --set vars.shot_noise=1.0 --set vars.read_noise=3.0 \
#     --sweep "vars.blur=[1.0, 2.0]" --sweep "vars.jpeg_quality=[null, 30]"
# To feed degraded frames to training, put the same node after each source.render of a
# graph and wire its frames where the render's were.
version: 1
name: degrade
seed: 7
vars:
  size: [160, 120]
  frames: 32
  blur: 0.0           # Gaussian lens blur, sigma in pixels
  shot_noise: 0.0     # variance per 8-bit level (1.0: 16 levels std at white)
  read_noise: 0.0     # std in 8-bit levels
  jpeg_quality: null  # 1-100, or null for none
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, antialias: 2, rotation_speed: 4.0, seed: 11}
  camera:
    op: frames.degrade
    in: {frames: video.frames}
    params: {blur: "${vars.blur}", shot_noise: "${vars.shot_noise}", read_noise: "${vars.read_noise}", jpeg_quality: "${vars.jpeg_quality}"}
  flow:
    op: flow.farneback
    in: {frames: camera.frames}
  flow_eval:
    op: eval.flow
    in: {flow: flow.flow, truth: video.flow, valid: video.valid, masks: video.masks}
  pairs:
    op: truth.matches
    in: {coords: video.coords}
    params: {pairs: consecutive, a_split: test, b_split: test, queries: 400}
  sift:
    op: baseline.dense_sift
    in: {frames: camera.frames, matches: [pairs.matches]}
  sift_eval:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, matches: pairs.matches, masks: video.masks}
    params: {tags: {test: video, method: SIFT, object: drill}}
