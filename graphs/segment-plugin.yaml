# graphs/flow.yaml with the segmentation done by a plugin: `segment.colour` from the
# example native plugin in plugins/examples/segment-colour (colour distance from the
# background colours of the image border, largest component, holes filled). Build it first:
#   cargo build --release -p descry-segment-colour
#   descry run graphs/segment-plugin.yaml
# The only changes from flow.yaml: the `plugins:` list and the `op:` line of node `segment`
# (plus its params, which are the plugin's). On macOS the library ends in .dylib.
version: 1
name: segment-plugin
seed: 2
plugins: [../target/release/libdescry_segment_colour.so]
nodes:
  video:
    op: source.render
    params: {object: figure, background: plain, size: [160, 120], frames: 30}
  segment:
    op: segment.colour
    in: {frames: video.frames, truth: video.masks}
    params: {threshold: 40}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: segment.masks}
    params: {masked: true, fb_check: true, fb_threshold: 1.0}
  masks:
    op: io.write_masks
    in: {masks: segment.masks}
  valid:
    op: io.write_masks
    in: {masks: flow.valid}
