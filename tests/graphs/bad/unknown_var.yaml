# expect-error: 9:20 `vars` has no entry `sise`
# expect-help: did you mean `size`?
version: 1
vars: {size: [8, 6]}
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small:
    op: frames.resize
    params: {size: "${vars.sise}"}
    in: {frames: frames.frames}
  write: {op: io.write_images, in: {frames: small.frames}}
