#!/usr/bin/env bash
# The object alone: graphs/dataset.yaml (its default since this study, vars.keep_background=false;
# run then as `--preset object-only-sift`, the same nodes) with `--preset sift-on-masked` at the targets
# (320x240, the drill and the figure, trained on the office video's train half, tested on
# its test half and on the clutter video), three training draws each. Every frame's
# background is blacked out by its mask (frames.mask) before the network sees it, in
# training and at test time, with 120 background non-matches a match on the blank
# background; dense SIFT is computed on the same blacked-out frames. The unmasked rows are
# the targets study's (2026-12-24-targets/run.sh) on the same renders. Sweeps under
# runs/object-only/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/object-only
[ -d "$D/data" ] || descry render --preset paper --size 320x240 --out "$D/data"
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --preset sift-on-masked --set vars.train="$PWD/$D/data/$obj-office" \
    --set vars.other="$PWD/$D/data/$obj-clutter" --set vars.object=$obj --metric fp_object --out "$D/$obj"
done
python3 docs/experiments/2026-12-24-targets/table.py drill=$D/drill figure=$D/figure
