# expect-error: 5:31 unknown node key `parms`
# expect-help: did you mean `params`?
version: 1
nodes:
  frames: {op: source.images, parms: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
