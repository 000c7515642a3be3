# expect-error: 4:43 `timeout` must be a positive number of seconds, at most one week
version: 1
plugins:
  - {exec: [python3, plugin.py], timeout: 1.0e20}
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
