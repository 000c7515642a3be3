# expect-error: 8:13 `step` must be at least 1 (node `frames`, source.images)
version: 1
nodes:
  frames:
    op: source.images
    params:
      dir: frames
      step: 0
  write: {op: io.write_images, in: {frames: frames.frames}}
