# expect-error: 9:18 bad param: invalid type: string "wide", expected u32 (node `small`, frames.resize)
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small:
    op: frames.resize
    in: {frames: frames.frames}
    params:
      size: [64, wide]
  write: {op: io.write_images, in: {frames: small.frames}}
