# expect-error: 1:1 the graph file is empty
