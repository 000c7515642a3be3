#!/usr/bin/env bash
# The main job both ways, three training draws each: the renderer's exact masks (the
# default) and the paper's pipeline as published, masks from the generic pretrained
# segmenter (IS-Net at 512x512; scripts/fetch-isnet.sh 512 first). Then the table.
set -euo pipefail
cd "$(dirname "$0")/../../.."
descry sweep graphs/train.yaml --out runs/published/truth
descry sweep graphs/train.yaml --preset pretrained-masks --out runs/published/isnet
python3 docs/experiments/2026-12-24-published-pipeline/table.py truth=runs/published/truth isnet=runs/published/isnet
