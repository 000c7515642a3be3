#!/usr/bin/env bash
# Pairs 1, 2, 4 and 8 frames apart on the paper graph at its default size (160x120, 32-frame
# videos, train halves of 16 frames, 10 epochs, hard negatives, the object alone on grey),
# three training draws, against the consecutive pairs of
# docs/experiments/2026-12-25-fill/paper-graph.sh's grey sweep (the same seeds and videos).
# Every setting is given in full, so the command stays valid as defaults change.
# Sweep folder under runs/gaps/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/gaps
descry sweep graphs/paper.yaml --set vars.keep_background=false --set vars.background_non_matches=120 \
  --set 'vars.background_fill=[124, 116, 104]' --set 'vars.flow_gaps=[1, 2, 4, 8]' \
  --metric fp_object --out "$D/paper"
python3 docs/experiments/2026-12-24-published-pipeline/table.py --segments drill_segment,figure_segment \
  --evals "e1_drill_ours=drill Test 1,e1_figure_ours=figure Test 1,e2_ours_same_xx=drill same bg Te-Te,e2_ours_diff_xx=drill diff. bg Te-Te" \
  consecutive=runs/fill/paper-grey gaps=$D/paper
