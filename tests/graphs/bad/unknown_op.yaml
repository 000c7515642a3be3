# expect-error: 6:9 unknown operator `source.imagse` in node `frames`
# expect-help: did you mean `source.images`?
version: 1
nodes:
  frames:
    op: source.imagse
    params: {dir: frames}
