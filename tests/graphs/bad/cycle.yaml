# expect-error: 6:3 cycle between nodes `a`, `b`, `c`
# The three transforms feed each other in a loop; `frames` is not on the cycle.
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  a: {op: frames.select, in: {frames: c.frames}}
  b: {op: frames.resize, in: {frames: a.frames}, params: {size: [8, 6]}}
  c: {op: frames.select, in: {frames: b.frames}}
  write: {op: io.write_images, in: {frames: c.frames}}
