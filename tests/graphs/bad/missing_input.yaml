# expect-error: 5:3 node `small` (frames.resize) needs input `frames` (frames)
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small: {op: frames.resize, params: {size: [8, 6]}}
  write: {op: io.write_images, in: {frames: small.frames}}
