#!/usr/bin/env bash
# The main job both ways, three training draws each: the renderer's exact masks (the
# default) and the paper's pipeline as published, masks from the generic pretrained
# segmenter (IS-Net at 512x512; scripts/fetch-isnet.sh 512 first). Then the table.
set -euo pipefail
cd "$(dirname "$0")/../../.."
descry sweep graphs/train.yaml --out runs/published/truth
descry sweep graphs/train.yaml --preset pretrained-masks --out runs/published/isnet
python3 docs/experiments/2026-12-24-published-pipeline/table.py truth=runs/published/truth isnet=runs/published/isnet
# The paper graph (default size: 160x120, 32-frame videos, 10 epochs), both ways.
descry sweep graphs/paper.yaml --out runs/published/paper-truth
descry sweep graphs/paper.yaml --preset pretrained-masks --out runs/published/paper-isnet
python3 docs/experiments/2026-12-24-published-pipeline/table.py --segments drill_segment,figure_segment \
  --evals "e1_drill_ours=drill Test 1,e1_figure_ours=figure Test 1,e2_ours_same_xx=drill same bg Te-Te,e2_ours_diff_xx=drill diff. bg Te-Te" \
  truth=runs/published/paper-truth isnet=runs/published/paper-isnet
# The paper graph's mask IoU (its segment nodes alone, uncached).
descry run graphs/paper.yaml --preset pretrained-masks --only drill_segment --only figure_segment --no-cache --out runs/published/paper-iou
