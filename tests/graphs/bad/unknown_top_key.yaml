# expect-error: 3:1 unknown top-level key `node`
# expect-help: did you mean `nodes`?
node:
  frames: {op: source.images, params: {dir: frames}}
version: 1
