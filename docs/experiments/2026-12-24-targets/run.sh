#!/usr/bin/env bash
# The issue's targets at 320x240: descry's renders of the drill and the figure, trained on the
# train half of the office video, tested against dense SIFT on the test half and on the
# clutter video (a background never trained on), three training draws each; then the same
# with background randomisation (noise behind half the pairs, background non-matches
# weighted 10x) and with scale augmentation on top; and the drill with pairs up to 8 frames
# apart. Sweep folders under runs/targets/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/targets
descry render --preset paper --size 320x240 --out "$D/data"
BG=(--set sample.params.background_non_matches=120 --set sample.params.randomize_background=true
    --set sample.params.randomize_probability=0.5 --set loss.params.background_weight=10
    --set loss.params.non_match_weight=0.5)
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data/$obj-office" --set vars.other="$PWD/$D/data/$obj-clutter" \
    --set vars.object=$obj --metric fp_object --out "$D/$obj"
done
for obj in drill figure; do
  descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data/$obj-office" --set vars.other="$PWD/$D/data/$obj-clutter" \
    --set vars.object=$obj "${BG[@]}" --metric fp_object --out "$D/$obj-bg"
done
descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data/drill-office" --set vars.other="$PWD/$D/data/drill-clutter" \
  --set vars.object=drill "${BG[@]}" --set sample.params.scale=0.5 --metric fp_object --out "$D/drill-bg-scale"
descry sweep graphs/dataset.yaml --set vars.train="$PWD/$D/data/drill-office" --set vars.other="$PWD/$D/data/drill-clutter" \
  --set vars.object=drill --set "vars.flow_gaps=[1, 2, 4, 8]" --metric fp_object --out "$D/drill-gaps"
python3 docs/experiments/2026-12-24-targets/table.py drill=$D/drill figure=$D/figure drill-bg=$D/drill-bg figure-bg=$D/figure-bg drill-bg-scale=$D/drill-bg-scale drill-gaps=$D/drill-gaps
