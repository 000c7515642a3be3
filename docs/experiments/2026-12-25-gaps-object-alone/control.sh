#!/usr/bin/env bash
# The budget-matched control for run.sh: consecutive pairs only (vars.flow_gaps=[1], the
# default when it ran) but 35 epochs instead of 10, so that training takes about as many
# steps as with gaps 1, 2, 4 and 8 (53 steps an epoch against 15: 10 x 53 / 15 = 35).
# Everything else as in run.sh: dataset.yaml with black fill, the figure at 320x240, three
# draws, the same renders. Sweeps under runs/gaps/control-*.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/gaps
[ -d "$D/data" ] || descry render --preset paper --size 320x240 --out "$D/data"
for obj in figure; do
  descry sweep graphs/dataset.yaml --set 'vars.flow_gaps=[1]' --set vars.epochs=35 --set 'vars.background_fill=[0, 0, 0]' \
    --set vars.train="$PWD/$D/data/$obj-office" --set vars.other="$PWD/$D/data/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/control-$obj"
done
python3 docs/experiments/2026-12-24-targets/table.py figure=$D/control-figure
