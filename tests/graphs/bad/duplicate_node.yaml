# expect-error: 6:3 duplicate node id `frames` (first defined at line 4)
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
  frames: {op: source.images, params: {dir: other}}
