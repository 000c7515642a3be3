# expect-error: 6:19 `dir`: `tests/graphs/bad/no-such-frames` does not exist (node `frames`, source.images)
# expect-help: paths in a graph are relative to the graph file's folder
version: 1
nodes:
  frames:
    params: {dir: no-such-frames}
    op: source.images
  write: {op: io.write_images, in: {frames: frames.frames}}
