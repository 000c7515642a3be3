#!/usr/bin/env bash
# The main job (graphs/train.yaml) with the object alone (its default from this study:
# vars.keep_background=false) and with whole frames as before (keep_background=true, no
# background non-matches), three training draws each; then one plain run, whose table the
# README quotes. Sweep folders under runs/object-only/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/object-only
descry sweep graphs/train.yaml --set 'vars.background_fill=[0, 0, 0]' --metric fp_object --out "$D/main-job"
descry sweep graphs/train.yaml --set vars.keep_background=true --set sample.params.background_non_matches=0 \
  --metric fp_object --out "$D/main-job-whole"
descry run graphs/train.yaml --set 'vars.background_fill=[0, 0, 0]' --out "$D/main-job-run"
