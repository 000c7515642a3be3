# expect-error: 6:7 zipped lists differ in length: `small.params.size` 2, `frames.params.dir` 1
# expect-help: lists in one `zip` entry vary together, so they need the same length
version: 1
sweep:
  zip:
    - {small.params.size: [[8, 6], [4, 3]], frames.params.dir: [frames]}
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small: {op: frames.resize, params: {size: [8, 6]}, in: {frames: frames.frames}}
  write: {op: io.write_images, in: {frames: small.frames}}
