#!/usr/bin/env bash
# One plain run of the main job (graphs/train.yaml with pairs 1, 2, 4 and 8 frames apart,
# its default since this study) from an empty node cache, whose table, timing and
# descriptor figure the README quotes. Run folder and its cache under runs/gaps/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/gaps
rm -rf "$D/readme-cache" "$D/main-job-run"
/usr/bin/time -v descry run graphs/train.yaml --no-progress --cache-dir "$D/readme-cache" --out "$D/main-job-run" 2>&1 |
  tee "$D/main-job-run.log" | grep -v '^\s*\(Page\|Vol\|Invol\|Swaps\|File\|Socket\|Signals\|Average\|Exit\|Minor\|Major\)'
