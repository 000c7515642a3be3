# The paper's method on your own data with ground truth: any two dataset folders in format
# v1 (docs/dataset-format.md) showing the same object, each with `masks` and `coords` layers
# and a train/test split. The network learns from the train split of `vars.train` only
# (Farnebäck flow on its frames, matches and non-matches on its masks); it is then tested
# against dense SIFT on that folder's test split and on `vars.other`, the object in other
# surroundings, with exact ground truth from the object coordinates. Writes results.md (the
# paper's tables: the false-positive percentile over the image and over the object, and
# where the best match lands: median pixel error, PCK@3/5/10), results.json and figures/.
#   descry render --preset paper --size 320x240 --out data/paper     # or bring your own folders
#   descry run graphs/dataset.yaml                                    # drill: office → clutter
#   descry run graphs/dataset.yaml --set vars.train=/data/mug-kitchen --set vars.other=/data/mug-desk --set vars.object=mug
#   descry sweep graphs/dataset.yaml                                  # three draws of the training
# Paths in `vars` are relative to this file. docs/dataset.md describes the protocol.
version: 1
name: dataset
seed: 7
vars:
  # The dataset folder to train on (its train split) and test on (its test split).
  train: ../data/paper/drill-office
  # The same object in other surroundings (never trained on; its split picks B's frames).
  other: ../data/paper/drill-clutter
  # The object's name in the tables.
  object: drill
  # Training: epochs over the sampled pairs, Adam's learning rate, encoder, and decoder
  # layout (resize: nearest ×2 + 3×3 convolutions, no checkerboard; batchnorm: the paper's
  # transposed convolutions).
  epochs: 10
  lr: 1.0e-4
  encoder: resnet34
  decoder: resize
  # false: the network sees the object alone, every frame's background blacked out by its
  # mask (frames.mask: the segmenter's in training, the folders' masks at test time), with
  # background non-matches on the blank background; true: whole frames, as in the paper
  # (then also --set sample.params.background_non_matches=0 for the paper's sampling).
  keep_background: false
  # The colour (RGB) frames.mask gives the blanked background when keep_background is
  # false: [0, 0, 0] is black; [124, 116, 104] is the networks' input normalisation mean,
  # which they read as 0.
  background_fill: [0, 0, 0]
  # Pairs for training: flow chained over these frame gaps (flow.compose), each gap giving
  # its own pairs, so an epoch has about as many steps per gap; [1] is the paper's
  # consecutive frames, and [1, 2, 4, 8] adds pairs up to eight frames (wider viewpoint
  # changes) apart.
  flow_gaps: [1, 2, 4, 8]
  # Scale augmentation of each pair's B: zoomed about its object by a factor in
  # [1 / (1 + s), 1 + s]; 0 is off.
  scale: 0.0
  # Evaluation: random frame pairs per table cell and query pixels (on the object) per pair.
  pairs: 10
  queries: 400
# Named override sets, chosen with `--preset NAME` (docs/graph-format.md, Presets).
presets:
  sift-on-masked:
    doc: "dense SIFT also computed on the blacked-out frames the network sees (the same input for both)"
    set:
      sift.in.frames: data_masked.frames
      sift_other.in.frames: other_masked.frames
sweep:
  # Each run draws the training again (samples, initial weights, batch order); the data and
  # the evaluation pairs stay the same, so the tables give mean ± std over the draws.
  seeds: {values: [1, 2, 3], nodes: [sample, fcn, train]}
nodes:
  # ------------------------------------------------------------------ data
  data:
    op: source.dataset
    params: {dir: "${vars.train}"}
  train_frames:
    op: source.dataset
    params: {dir: "${vars.train}", split: train}
  other:
    op: source.dataset
    params: {dir: "${vars.other}"}

  # ------------------------------------------------------------------ training
  segment:
    op: segment.truth
    in: {frames: train_frames.frames, truth: train_frames.masks}
  flow:
    op: flow.farneback
    in: {frames: train_frames.frames, masks: segment.masks}
    params: {masked: true, fb_check: true}
  chain:
    op: flow.compose
    in: {flow: flow.flow, valid: flow.valid, masks: segment.masks}
    params: {gaps: "${vars.flow_gaps}"}
  train_masked:
    op: frames.mask
    in: {frames: train_frames.frames, masks: segment.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  sample:
    op: sample.pairs
    # background_non_matches: per match, non-matches on B's background (here the blank one),
    # so that the background's descriptors keep away from the object's.
    in: {frames: train_masked.frames, masks: segment.masks, flow: chain.flow, valid: chain.valid}
    params: {matches: 2500, non_matches: 120, background_non_matches: 120, scale: "${vars.scale}"}
  fcn:
    op: model.fcn
    params: {encoder: "${vars.encoder}", decoder: "${vars.decoder}", dim: 16}
  loss:
    op: loss.contrastive
    # hard_negatives averages the non-match term over the non-matches still inside the
    # margin (Dense Object Nets) instead of over all of them (the paper's).
    params: {margin: 0.5, hard_negatives: true}
  train:
    op: train.fit
    in: {model: fcn.model, samples: sample.samples, loss: loss.loss}
    params: {epochs: "${vars.epochs}", batch: 2, lr: "${vars.lr}"}
  data_masked:
    op: frames.mask
    in: {frames: data.frames, masks: data.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  other_masked:
    op: frames.mask
    in: {frames: other.frames, masks: other.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  ours:
    op: model.describe
    in: {model: train.model, frames: data_masked.frames}
  ours_other:
    op: model.describe
    in: {model: train.model, frames: other_masked.frames}
  figure:
    op: io.write_descriptors
    # Frames of the other surroundings beside their descriptor images (PCA on the object).
    in: {descriptors: ours_other.descriptors, frames: other.frames, masks: other.masks}
    params: {npy: false}

  # ------------------------------------------------------------------ dense SIFT
  sift:
    op: baseline.dense_sift
    in: {frames: data.frames, matches: [t1.matches, t2_same_tt.matches, t2_same_tx.matches, t2_same_xx.matches, t2_diff_tt.matches, t2_diff_tx.matches, t2_diff_xx.matches]}
  sift_other:
    op: baseline.dense_sift
    in: {frames: other.frames, matches_b: [t2_diff_tt.matches, t2_diff_tx.matches, t2_diff_xx.matches]}

  # ------------------------------------------------------------------ ground truth
  # Test 1: consecutive test frames. Test 2: random pairs, A from the training folder's
  # train or test split, B from the same folder (same background) or from `vars.other`.
  t1:
    op: truth.matches
    in: {coords: data.coords}
    params: {pairs: consecutive, a_split: test, b_split: test, queries: "${vars.queries}"}
  t2_same_tt:
    op: truth.matches
    in: {coords: data.coords}
    params: {pairs: random, count: "${vars.pairs}", a_split: train, b_split: train, queries: "${vars.queries}"}
  t2_same_tx:
    op: truth.matches
    in: {coords: data.coords}
    params: {pairs: random, count: "${vars.pairs}", a_split: train, b_split: test, queries: "${vars.queries}"}
  t2_same_xx:
    op: truth.matches
    in: {coords: data.coords}
    params: {pairs: random, count: "${vars.pairs}", a_split: test, b_split: test, queries: "${vars.queries}"}
  t2_diff_tt:
    op: truth.matches
    in: {coords: data.coords, coords_b: other.coords}
    params: {pairs: random, count: "${vars.pairs}", a_split: train, b_split: train, queries: "${vars.queries}"}
  t2_diff_tx:
    op: truth.matches
    in: {coords: data.coords, coords_b: other.coords}
    params: {pairs: random, count: "${vars.pairs}", a_split: train, b_split: test, queries: "${vars.queries}"}
  t2_diff_xx:
    op: truth.matches
    in: {coords: data.coords, coords_b: other.coords}
    params: {pairs: random, count: "${vars.pairs}", a_split: test, b_split: test, queries: "${vars.queries}"}

  # ------------------------------------------------------------------ evaluations
  e1_ours:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, matches: t1.matches, masks: data.masks}
    params: {tags: {test: video, method: ours, object: "${vars.object}"}}
  e1_sift:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, matches: t1.matches, masks: data.masks}
    params: {tags: {test: video, method: SIFT, object: "${vars.object}"}}
  e2_ours_same_tt:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, matches: t2_same_tt.matches, masks: data.masks}
    params: {tags: {test: pairs, method: ours, object: "${vars.object}", background: same, split: train-train}}
  e2_ours_same_tx:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, matches: t2_same_tx.matches, masks: data.masks}
    params: {tags: {test: pairs, method: ours, object: "${vars.object}", background: same, split: train-test}}
  e2_ours_same_xx:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, matches: t2_same_xx.matches, masks: data.masks}
    params: {tags: {test: pairs, method: ours, object: "${vars.object}", background: same, split: test-test}}
  e2_ours_diff_tt:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, descriptors_b: ours_other.descriptors, matches: t2_diff_tt.matches, masks_b: other.masks}
    params: {tags: {test: pairs, method: ours, object: "${vars.object}", background: different, split: train-train}}
  e2_ours_diff_tx:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, descriptors_b: ours_other.descriptors, matches: t2_diff_tx.matches, masks_b: other.masks}
    params: {tags: {test: pairs, method: ours, object: "${vars.object}", background: different, split: train-test}}
  e2_ours_diff_xx:
    op: eval.correspondence
    in: {descriptors: ours.descriptors, descriptors_b: ours_other.descriptors, matches: t2_diff_xx.matches, masks_b: other.masks}
    params: {tags: {test: pairs, method: ours, object: "${vars.object}", background: different, split: test-test}}
  e2_sift_same_tt:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, matches: t2_same_tt.matches, masks: data.masks}
    params: {tags: {test: pairs, method: SIFT, object: "${vars.object}", background: same, split: train-train}}
  e2_sift_same_tx:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, matches: t2_same_tx.matches, masks: data.masks}
    params: {tags: {test: pairs, method: SIFT, object: "${vars.object}", background: same, split: train-test}}
  e2_sift_same_xx:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, matches: t2_same_xx.matches, masks: data.masks}
    params: {tags: {test: pairs, method: SIFT, object: "${vars.object}", background: same, split: test-test}}
  e2_sift_diff_tt:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, descriptors_b: sift_other.descriptors, matches: t2_diff_tt.matches, masks_b: other.masks}
    params: {tags: {test: pairs, method: SIFT, object: "${vars.object}", background: different, split: train-train}}
  e2_sift_diff_tx:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, descriptors_b: sift_other.descriptors, matches: t2_diff_tx.matches, masks_b: other.masks}
    params: {tags: {test: pairs, method: SIFT, object: "${vars.object}", background: different, split: train-test}}
  e2_sift_diff_xx:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, descriptors_b: sift_other.descriptors, matches: t2_diff_xx.matches, masks_b: other.masks}
    params: {tags: {test: pairs, method: SIFT, object: "${vars.object}", background: different, split: test-test}}

  results:
    op: report.paper
    in:
      evals: [e1_ours.eval, e1_sift.eval,
              e2_ours_same_tt.eval, e2_ours_same_tx.eval, e2_ours_same_xx.eval,
              e2_ours_diff_tt.eval, e2_ours_diff_tx.eval, e2_ours_diff_xx.eval,
              e2_sift_same_tt.eval, e2_sift_same_tx.eval, e2_sift_same_xx.eval,
              e2_sift_diff_tt.eval, e2_sift_diff_tx.eval, e2_sift_diff_xx.eval]
    params: {title: "Visual descriptor learning on a dataset: train on one folder's train split, test on its test split and on other surroundings"}
