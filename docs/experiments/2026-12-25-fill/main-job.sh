#!/usr/bin/env bash
# The main job (graphs/train.yaml: the object alone, 160x120, the drill) with the grey fill
# (vars.background_fill: the networks' input normalisation mean) instead of black, three
# training draws; then one plain run with it, whose table the README quotes. The black rows
# are docs/experiments/2026-12-25-object-only/main-job.sh's. Sweep folders under runs/fill/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/fill
grey=(--set 'vars.background_fill=[124, 116, 104]')
descry sweep graphs/train.yaml "${grey[@]}" --metric fp_object --out "$D/main-job"
descry run graphs/train.yaml "${grey[@]}" --out "$D/main-job-run"
