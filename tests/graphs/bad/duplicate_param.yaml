# expect-error: 8:53 `small.params.size` is given twice (first at 8:39)
# expect-error: 5:20 `vars.n` is given twice (first at 5:8)
# expect-help: keep one of them: YAML would silently use only one
version: 1
vars: {n: 1, m: 2, n: 3}
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small: {op: frames.resize, params: {size: [8, 6], size: [4, 3]}, in: {frames: frames.frames}}
  write: {op: io.write_images, in: {frames: small.frames}}
