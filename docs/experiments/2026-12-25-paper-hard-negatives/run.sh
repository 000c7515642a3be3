#!/usr/bin/env bash
# Hard negatives on the paper graph (default size: 160x120, 32-frame videos, 10 epochs),
# both objects, three training draws each way: the mean over all non-matches (the paper's
# loss; the graph's default before this study) and over the hard negatives (its default
# after it). Sweep folders under runs/paper-hard/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/paper-hard
descry sweep graphs/paper.yaml --set loss.params.hard_negatives=false --metric fp_object --out "$D/paper-truth"
descry sweep graphs/paper.yaml --set loss.params.hard_negatives=true --metric fp_object --out "$D/paper-hard"
python3 docs/experiments/2026-12-24-published-pipeline/table.py --segments drill_segment,figure_segment \
  --evals "e1_drill_ours=drill Test 1,e1_figure_ours=figure Test 1,e2_ours_same_xx=drill same bg Te-Te,e2_ours_diff_xx=drill diff. bg Te-Te" \
  all=$D/paper-truth hard=$D/paper-hard
