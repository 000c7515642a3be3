# expect-error: 2:10 unsupported graph format version 3
version: 3
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
