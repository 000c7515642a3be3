#!/usr/bin/env bash
# The object alone on a grey background at the targets: graphs/dataset.yaml (the object
# alone by default, 120 background non-matches) with vars.background_fill set to the
# networks' input normalisation mean instead of black, at 320x240, the drill and the figure
# (trained on the office video's train half, tested on its test half and on the clutter
# video), three training draws each. The black rows are
# docs/experiments/2026-12-25-object-only/run.sh's (the same renders and seeds); dense SIFT
# here runs on whole frames (dataset.yaml's default). Sweeps under runs/fill/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/fill
[ -d "$D/data" ] || descry render --preset paper --size 320x240 --out "$D/data"
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set 'vars.background_fill=[124, 116, 104]' \
    --set vars.train="$PWD/$D/data/$obj-office" --set vars.other="$PWD/$D/data/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/$obj"
done
python3 docs/experiments/2026-12-24-targets/table.py drill=$D/drill figure=$D/figure
