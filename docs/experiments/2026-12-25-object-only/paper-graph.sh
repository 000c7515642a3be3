#!/usr/bin/env bash
# The paper graph at its default size (160x120, 32-frame videos, 10 epochs) with the object
# alone (keep_background=false, 120 background non-matches) against whole frames (the
# graph's default; hard negatives on in both), three training draws each. Sweep folders
# under runs/object-only/ and runs/paper-hard/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/object-only
descry sweep graphs/paper.yaml --set vars.keep_background=false --set vars.background_non_matches=120 \
  --set 'vars.background_fill=[0, 0, 0]' --metric fp_object --out "$D/paper"
[ -f runs/paper-hard/paper-hard/results.csv ] || descry sweep graphs/paper.yaml --preset whole-frames --metric fp_object --out runs/paper-hard/paper-hard
python3 docs/experiments/2026-12-24-published-pipeline/table.py --segments drill_segment,figure_segment \
  --evals "e1_drill_ours=drill Test 1,e1_figure_ours=figure Test 1,e2_ours_same_xx=drill same bg Te-Te,e2_ours_diff_xx=drill diff. bg Te-Te" \
  whole=runs/paper-hard/paper-hard object=$D/paper
