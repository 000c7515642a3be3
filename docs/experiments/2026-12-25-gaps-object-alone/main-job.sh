#!/usr/bin/env bash
# Pairs further apart on the main job (graphs/train.yaml as shipped: the object alone on
# grey, 160x120, the drill's 24-frame video), three training draws: a flow.compose node
# chains the Farnebäck flow over gaps 1, 2, 4 and 8 and feeds sample.pairs, as
# graphs/dataset.yaml's `chain` does. The consecutive-pair rows are
# docs/experiments/2026-12-25-fill/main-job.sh's grey sweep (the same seeds and videos).
# Sweep folder under runs/gaps/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
descry sweep graphs/train.yaml \
  --set 'nodes.chain={op: flow.compose, in: {flow: flow.flow, valid: flow.valid, masks: segment.masks}, params: {gaps: [1, 2, 4, 8]}}' \
  --set sample.in.flow=chain.flow --set sample.in.valid=chain.valid --metric fp_object --out runs/gaps/main-job
