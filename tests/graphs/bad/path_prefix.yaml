# expect-error: 8:22 `prefix` "../../x_" is a path; it must be a file-name prefix (no `/`, `\` or `..`)
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write:
    op: io.write_images
    in: {frames: frames.frames}
    params: {prefix: ../../x_}
