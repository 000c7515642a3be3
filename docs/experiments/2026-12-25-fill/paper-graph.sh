#!/usr/bin/env bash
# The paper graph at its default size (160x120, 32-frame videos, 10 epochs, hard negatives)
# with the object alone on a grey background (vars.background_fill: the networks' input
# normalisation mean, which they read as 0; the graph's default since this study) against
# the black fill and against whole frames (docs/experiments/2026-12-25-object-only/
# paper-graph.sh's two sweeps; the whole frames were not rerun here), three training draws
# each. Every setting is given in full, so the commands stay valid as defaults change.
# Sweep folders under runs/fill/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/fill
object_alone=(--set vars.keep_background=false --set vars.background_non_matches=120)
descry sweep graphs/paper.yaml "${object_alone[@]}" --set 'vars.background_fill=[124, 116, 104]' \
  --metric fp_object --out "$D/paper-grey"
[ -f "$D/paper-black/results.csv" ] || descry sweep graphs/paper.yaml "${object_alone[@]}" \
  --set 'vars.background_fill=[0, 0, 0]' --metric fp_object --out "$D/paper-black"
[ -f "$D/paper-whole/results.csv" ] || descry sweep graphs/paper.yaml --preset whole-frames \
  --metric fp_object --out "$D/paper-whole"
python3 docs/experiments/2026-12-24-published-pipeline/table.py --segments drill_segment,figure_segment \
  --evals "e1_drill_ours=drill Test 1,e1_figure_ours=figure Test 1,e2_ours_same_xx=drill same bg Te-Te,e2_ours_diff_xx=drill diff. bg Te-Te" \
  whole=$D/paper-whole black=$D/paper-black grey=$D/paper-grey
