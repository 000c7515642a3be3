# expect-error: 2:1 a graph file must be a mapping, found a sequence
- version: 1
- nodes: {}
