# expect-error: 9:36 bad param: unknown variant `bicubic`
# expect-help: `filter` (name): Resampling filter: nearest, triangle, catmull_rom, gaussian or lanczos3.
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  small:
    op: frames.resize
    in: {frames: frames.frames}
    params: {size: [8, 6], filter: bicubic}
  write: {op: io.write_images, in: {frames: small.frames}}
