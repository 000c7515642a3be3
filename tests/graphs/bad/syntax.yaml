# expect-error: 5:3 invalid YAML: while parsing a flow mapping
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}
  small: {op: frames.resize, in: {frames: frames.frames}, params: {size: [8, 6]}}
