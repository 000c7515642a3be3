#!/usr/bin/env bash
# Pairs further apart with the object alone, at the targets: graphs/dataset.yaml as
# shipped (the object alone, black fill, 120 background non-matches) with the flow chained
# over frame gaps 1, 2, 4 and 8 (vars.flow_gaps) instead of consecutive pairs only, at
# 320x240 on the drill and the figure (each trained on its office video's train half, tested
# on its test half and on its clutter video), three training draws. The consecutive-pair rows are
# docs/experiments/2026-12-25-object-only/run.sh's (the same renders and seeds). Renders
# and sweeps under runs/gaps/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/gaps
[ -d "$D/data" ] || descry render --preset paper --size 320x240 --out "$D/data"
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set 'vars.flow_gaps=[1, 2, 4, 8]' --set 'vars.background_fill=[0, 0, 0]' \
    --set vars.train="$PWD/$D/data/$obj-office" --set vars.other="$PWD/$D/data/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/$obj"
done
python3 docs/experiments/2026-12-24-targets/table.py drill=$D/drill figure=$D/figure
