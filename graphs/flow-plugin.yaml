# graphs/flow.yaml with the flow computed by a plugin: `flow.blockmatch` from the example
# native plugin in plugins/examples/flow-blockmatch (block matching in pure Rust). Build the
# plugin first, then run:
#   cargo build --release -p descry-flow-blockmatch
#   descry run graphs/flow-plugin.yaml
# The only changes from flow.yaml: the `plugins:` list and the `op:` line of node `flow`
# (plus its params, which are the plugin's). On macOS the library ends in .dylib.
version: 1
name: flow-plugin
seed: 2
plugins: [../target/release/libdescry_flow_blockmatch.so]
nodes:
  video:
    op: source.render
    params: {object: figure, background: clutter, size: [160, 120], frames: 30}
  segment:
    op: segment.motion
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.blockmatch
    in: {frames: video.frames, masks: segment.masks}
    params: {block: 8, radius: 8}
  masks:
    op: io.write_masks
    in: {masks: segment.masks}
  valid:
    op: io.write_masks
    in: {masks: flow.valid}
