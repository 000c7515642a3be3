#!/usr/bin/env bash
# Resolution: the targets study's recipe (graphs/dataset.yaml, defaults) on the same scenes
# rendered at 160x120 instead of 320x240, three training draws per object; then the
# 160x120 networks applied unchanged to the 320x240 frames (trained small, tested at the
# targets' size: the train node is the same, so the sweep's cache serves it). The 320x240
# rows are the targets study's sweep (2026-12-24-targets/run.sh) on the same scenes.
# Sweep folders under runs/resolution/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/resolution
[ -d "$D/data160" ] || descry render --preset paper --size 160x120 --out "$D/data160"
[ -d "$D/data320" ] || descry render --preset paper --size 320x240 --out "$D/data320"
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data160/$obj-office" \
    --set vars.other="$PWD/$D/data160/$obj-clutter" --set vars.object=$obj --metric fp_object --out "$D/$obj-160"
done
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data160/$obj-office" \
    --set data.params.dir="$PWD/$D/data320/$obj-office" --set vars.other="$PWD/$D/data320/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/$obj-160on320"
done
python3 docs/experiments/2026-12-24-targets/table.py drill-160=$D/drill-160 figure-160=$D/figure-160 \
  drill-160on320=$D/drill-160on320 figure-160on320=$D/figure-160on320
