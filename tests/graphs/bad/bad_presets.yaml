# expect-error: 11:14 preset `wide` extends an unknown preset `fast`
# expect-help: did you mean `faster`?
# expect-error: 13:5 unknown preset key `sett`
version: 1
nodes:
  frames: {op: source.images, params: {dir: frames}}
presets:
  faster:
    set: {frames.params.fps: 10}
  wide:
    extends: fast
  typo:
    sett: {frames.params.fps: 3}
