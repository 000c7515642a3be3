# expect-error: 8:18 node `frames` (source.images) has no output `frame`
# expect-help: did you mean `frames`?
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small:
    op: frames.resize
    in: {frames: frames.frame}
    params: {size: [8, 6]}
