# expect-error: 6:45 `frames` is not of the form `node.output`
# expect-help: wire an input as `port: node.output`
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames}}
