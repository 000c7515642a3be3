# expect-error: 8:18 input `frames` refers to unknown node `frmes`
# expect-help: did you mean `frames`?
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small:
    op: frames.resize
    in: {frames: frmes.frames}
    params: {size: [8, 6]}
