#!/usr/bin/env bash
# Pairs up to 16 frames apart, at the targets: graphs/dataset.yaml with the object alone
# (black fill, 120 background non-matches) and the flow chained over frame gaps 1, 2, 4, 8
# and 16 (vars.flow_gaps) instead of 1, 2, 4 and 8, at 320x240 on the figure, then the drill
# (each trained on its office video's train half of 30 frames, tested on its test half and
# on its clutter video), three training draws. The baseline rows are
# docs/experiments/2026-12-25-gaps-object-alone/run.sh's sweeps (the same renders and seeds).
# Every setting is given in full, so the command stays valid as defaults change.
# Sweeps under runs/gaps16/; the renders are the gaps study's, made here if absent.
set -euo pipefail
cd "$(dirname "$0")/../../.."
R=runs/gaps/data D=runs/gaps16
[ -d "$R" ] || descry render --preset paper --size 320x240 --out "$R"
for obj in ${OBJECTS:-figure drill}; do
  descry sweep graphs/dataset.yaml --set 'vars.flow_gaps=[1, 2, 4, 8, 16]' --set 'vars.background_fill=[0, 0, 0]' \
    --set vars.keep_background=false --set vars.train="$PWD/$R/$obj-office" --set vars.other="$PWD/$R/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/$obj"
  python3 docs/experiments/2026-12-24-targets/table.py "$obj (gaps 1-8)=runs/gaps/$obj" "$obj (gaps 1-16)=$D/$obj"
done
