#!/usr/bin/env bash
# Adam's learning rate at the targets: graphs/dataset.yaml with the object alone (black fill,
# 120 background non-matches) and pairs 1, 2, 4 and 8 frames apart, with vars.lr 3e-4
# instead of the paper's 1e-4 (the same 530 steps), at 320x240 on the figure, then the drill
# (each trained on its office video's train half, tested on its test half and on its clutter
# video), three training draws. The 1e-4 rows are
# docs/experiments/2026-12-25-gaps-object-alone/run.sh's sweeps (the same renders and seeds).
# Every setting is given in full, so the command stays valid as defaults change.
# Sweeps under runs/lr/; the renders are the gaps study's, made here if absent.
set -euo pipefail
cd "$(dirname "$0")/../../.."
R=runs/gaps/data D=runs/lr
[ -d "$R" ] || descry render --preset paper --size 320x240 --out "$R"
for obj in ${OBJECTS:-figure drill}; do
  descry sweep graphs/dataset.yaml --set vars.lr=3.0e-4 --set 'vars.flow_gaps=[1, 2, 4, 8]' \
    --set 'vars.background_fill=[0, 0, 0]' --set vars.keep_background=false \
    --set vars.train="$PWD/$R/$obj-office" --set vars.other="$PWD/$R/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/$obj"
  python3 docs/experiments/2026-12-24-targets/table.py "$obj (lr 1e-4)=runs/gaps/$obj" "$obj (lr 3e-4)=$D/$obj"
done
