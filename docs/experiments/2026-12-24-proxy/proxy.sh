#!/bin/sh
# The ground-truth-free check of graphs/video.yaml (truth.flow: matches from a
# forward-backward-checked Farnebäck flow between consecutive frames) against exact ground
# truth (truth.matches from coordinate maps) on the main job's held-out video with the
# unseen background: the same descriptors (ours) and dense SIFT scored both ways.
set -e
descry run graphs/train.yaml --out "${1:-runs/proxy-check}" --only 'e_*' \
  --set 'nodes.other_flow={op: flow.farneback, in: {frames: test_other.frames, masks: test_other.masks}, params: {masked: true, fb_check: true}}' \
  --set 'nodes.proxy={op: truth.flow, in: {flow: other_flow.flow, valid: other_flow.valid, masks: test_other.masks}, params: {queries: 400}}' \
  --set 'nodes.exact={op: truth.matches, in: {coords: test_other.coords}, params: {pairs: consecutive, queries: 400}}' \
  --set 'nodes.sift={op: baseline.dense_sift, in: {frames: test_other.frames, matches: [proxy.matches, exact.matches]}}' \
  --set 'nodes.e_ours_proxy={op: eval.correspondence, in: {descriptors: describe_other.descriptors, matches: proxy.matches, masks: test_other.masks}, params: {label: ours vs flow matches}}' \
  --set 'nodes.e_ours_exact={op: eval.correspondence, in: {descriptors: describe_other.descriptors, matches: exact.matches, masks: test_other.masks}, params: {label: ours vs exact}}' \
  --set 'nodes.e_sift_proxy={op: eval.correspondence, in: {descriptors: sift.descriptors, matches: proxy.matches, masks: test_other.masks}, params: {label: SIFT vs flow matches}}' \
  --set 'nodes.e_sift_exact={op: eval.correspondence, in: {descriptors: sift.descriptors, matches: exact.matches, masks: test_other.masks}, params: {label: SIFT vs exact}}'
