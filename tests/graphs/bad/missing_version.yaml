# expect-error: 1:1 missing `version`
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
