# The quickstart graph: reads the bundled procedural frames and runs two independent
# branches on them (a resize and a time subsampling), each written out as PNGs.
# Run it with:  descry run graphs/quickstart.yaml
# Swap a parameter from the command line:  --set small.params.size=[64,48]
version: 1
name: quickstart
description: Read frames, resize them and subsample them in two parallel branches.
seed: 7
vars:
  size: [48, 36]
nodes:
  frames:
    op: source.images
    params: {dir: data/quickstart-frames, fps: 30}
  small:
    op: frames.resize
    in: {frames: frames.frames}
    params: {size: "${vars.size}", filter: lanczos3}
  every_other:
    op: frames.select
    in: {frames: frames.frames}
    params: {step: 2}
  write_small:
    op: io.write_images
    in: {frames: small.frames}
    params: {prefix: small_}
  write_every_other:
    op: io.write_images
    in: {frames: every_other.frames}
