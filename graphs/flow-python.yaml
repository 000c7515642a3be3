# graphs/flow.yaml with the flow computed by an out-of-process plugin: `flow.lk_numpy`, a
# dense pyramidal Lucas-Kanade in NumPy (plugins/examples/python/flow_lk.py), spoken to over
# stdin/stdout (docs/plugins.md, "Out-of-process plugins"). Needs python3 with numpy.
#   descry run graphs/flow-python.yaml
# The only changes from flow.yaml: the `plugins:` entry and the `op:` line of node `flow`
# (plus its params, which are the plugin's).
version: 1
name: flow-python
seed: 2
plugins:
  - {exec: [python3, ../plugins/examples/python/flow_lk.py], timeout: 300}
nodes:
  video:
    op: source.render
    params: {object: figure, background: clutter, size: [160, 120], frames: 30}
  segment:
    op: segment.motion
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.lk_numpy
    in: {frames: video.frames, masks: segment.masks}
    params: {window: 9, levels: 3}
  masks:
    op: io.write_masks
    in: {masks: segment.masks}
  valid:
    op: io.write_masks
    in: {masks: flow.valid}
