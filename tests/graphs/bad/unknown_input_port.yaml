# expect-error: 8:10 `frames.resize` has no input port `frame`
# expect-help: did you mean `frames`?
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small:
    op: frames.resize
    in: {frame: frames.frames}
    params: {size: [8, 6]}
