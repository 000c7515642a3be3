# expect-error: 4:7 the graph name "../../x" is not a plain name
# expect-help: a graph's name names its run directory under `runs/`: use letters, digits, `-` and `_`, no `/` or `..`; pass `--out DIR` to put a run elsewhere
version: 1
name: ../../x
nodes:
  frames: {op: source.images, params: {dir: frames}}
  write: {op: io.write_images, in: {frames: frames.frames}}
