# expect-error: 5:13 missing required param `dir` (node `frames`, source.images)
version: 1
nodes:
  frames:
    params: {fps: 30}
    op: source.images
  write: {op: io.write_images, in: {frames: frames.frames}}
