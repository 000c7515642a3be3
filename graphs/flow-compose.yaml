# How far can optical flow be chained? flow.compose follows each pixel through g
# consecutive flow fields to get flow between frames g steps apart (wider viewpoint
# changes for sample.pairs, see graphs/paper.yaml's vars.flow_gaps). This graph scores the
# chained estimate against the chained exact flow of the renderer, over the pixels the
# chain keeps (valid at every step and on the object throughout), per gap and flow method.
#   descry sweep graphs/flow-compose.yaml     (results.md: object EPE per variant)
#   descry run graphs/flow-compose.yaml --set "vars.gaps=[4]"
#   descry sweep graphs/flow-compose.yaml --set "vars.size=[640,480]" --set vars.frames=120
#     (the paper-size drill video of graphs/paper.yaml: Farnebäck's defaults lose the flat
#     body there, docs/operators.md; 6 min on 2 cores)
version: 1
name: flow-compose
seed: 3
vars:
  gaps: [1]
  size: [160, 120]
  frames: 32
sweep:
  grid:
    flow.op: [flow.farneback, flow.dis, flow.tvl1]
    vars.gaps: [[1], [2], [4], [8], [16]]
nodes:
  video:
    op: source.render
    params: {object: drill, background: office, size: "${vars.size}", frames: "${vars.frames}", light_variation: 1.0, antialias: 2, rotation_speed: 4.0, seed: 11}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: video.masks}
    params: {masked: true, fb_check: true}
  chain:
    op: flow.compose
    in: {flow: flow.flow, valid: flow.valid, masks: video.masks}
    params: {gaps: "${vars.gaps}"}
  # The exact flow chained the same way, without validity: the surface point's true path.
  truth_chain:
    op: flow.compose
    in: {flow: video.flow}
    params: {gaps: "${vars.gaps}"}
  eval:
    op: eval.flow
    in: {flow: chain.flow, truth: truth_chain.flow, valid: chain.valid, masks: video.masks}
