# expect-error: 9:14 unknown param `steps` (node `half`, frames.select)
# expect-help: did you mean `step`?
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  half:
    op: frames.select
    in: {frames: frames.frames}
    params: {steps: 2}
  write: {op: io.write_images, in: {frames: half.frames}}
