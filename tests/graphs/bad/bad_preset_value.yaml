# The graph itself is valid; `descry validate` checks each preset on top of it.
# expect-error: 15:11 unknown param `steps` (node `half`, frames.select)
# expect-help: did you mean `step`?
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  half:
    op: frames.select
    in: {frames: frames.frames}
    params: {step: 2}
  write: {op: io.write_images, in: {frames: half.frames}}
presets:
  faster:
    doc: every fourth frame
    set: {half.params.steps: 4}
