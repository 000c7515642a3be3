# expect-error: 9:18 type mismatch: input `frames` of `again` takes frames, but `write.files` is files
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
  again:
    op: frames.resize
    params: {size: [8, 6]}
    in: {frames: write.files}
