#!/usr/bin/env bash
# Budget: the drill and the figure at the issue's targets (320x240, trained on the office video's train half,
# tested on its test half and on the clutter video) with twice the default epochs (20 for
# 10), three training draws. The 10-epoch rows are the targets study's sweep
# (2026-12-24-targets/run.sh), on the same data. Sweep folder under runs/targets/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/targets
[ -d "$D/data" ] || descry render --preset paper --size 320x240 --out "$D/data"
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data/$obj-office" --set vars.other="$PWD/$D/data/$obj-clutter" \
    --set vars.object=$obj --set vars.epochs=20 --metric fp_object --out "$D/$obj-e20"
done
python3 docs/experiments/2026-12-24-targets/table.py drill-e20=$D/drill-e20 figure-e20=$D/figure-e20
