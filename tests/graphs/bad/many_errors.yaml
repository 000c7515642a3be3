# Every problem is reported in one pass, in file order.
# expect-error: 10:9 unknown operator `frames.rezise`
# expect-error: 12:45 input `frames` refers to unknown node `smal`
# expect-error: 13:3 node `write2` (io.write_images) needs input `frames` (frames)
# expect-error: 8:59 bad param: invalid type: string "x", expected usize
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames, step: x}}
  small:
    op: frames.rezise
    in: {frames: frames.frames}
  write: {op: io.write_images, in: {frames: smal.frames}}
  write2: {op: io.write_images}
