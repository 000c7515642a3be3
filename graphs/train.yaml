# The paper's pipeline, small enough for a 2-core CPU (about 7 minutes there): render a video
# of the drill, segment it, compute Farnebäck flow on the masked frames, chain it into pairs
# up to eight frames apart, sample matches and non-matches from the flow, and train a
# ResNet-34 FCN with the pixelwise contrastive loss.
# Then describe two held-out videos (new trajectories; the office background seen in training
# and the unseen clutter background) and evaluate the descriptors against exact ground truth:
# the paper's false-positive percentile, over the image and over the object.
#   descry run graphs/train.yaml          (Ctrl-C stops it; --resume RUN_DIR goes on)
# Swap any operator by editing its `op:` line (flow.dis, segment.motion, …) or with --set.
# The paper-size variant is graphs/train-paper.yaml.
#   descry sweep graphs/train.yaml --sweep "fcn.params.decoder=[batchnorm, resize]"
# compares settings over three draws of the training (the section below; `run` ignores it).
version: 1
name: train
seed: 1
vars:
  size: [160, 120]
  object: drill
  # false: the network sees the object alone, every frame's background set to
  # background_fill by its mask (frames.mask: the segmenter's in training, the test videos'
  # at test time), with background non-matches on the blank background; true: whole
  # frames, as in the paper.
  keep_background: false
  # The colour (RGB) frames.mask gives the blanked background when keep_background is
  # false: [124, 116, 104] is the networks' input normalisation mean, which they read as 0;
  # [0, 0, 0] is black.
  background_fill: [124, 116, 104]
  # Pairs for training: flow chained over these frame gaps (flow.compose), each gap giving
  # its own pairs, so an epoch has about as many steps per gap; [1] is the paper's
  # consecutive frames, and [1, 2, 4, 8] adds pairs up to eight frames (wider viewpoint
  # changes) apart.
  flow_gaps: [1, 2, 4, 8]
presets:
  pretrained-masks:
    doc: "the paper's pipeline as published: masks from IS-Net (generic salient-object segmenter, scripts/fetch-isnet.sh), not the renderer's"
    set:
      segment.op: segment.onnx
      segment.params: {model: ../data/models/isnet-512.onnx, input_size: [512, 512], mean: [128, 128, 128], std: [256, 256, 256]}
      # The test videos' backgrounds are blacked out by the same segmenter's masks.
      nodes.segment_same: {op: segment.onnx, in: {frames: test_same.frames, truth: test_same.masks}, params: {model: ../data/models/isnet-512.onnx, input_size: [512, 512], mean: [128, 128, 128], std: [256, 256, 256]}}
      nodes.segment_other: {op: segment.onnx, in: {frames: test_other.frames, truth: test_other.masks}, params: {model: ../data/models/isnet-512.onnx, input_size: [512, 512], mean: [128, 128, 128], std: [256, 256, 256]}}
      same_masked.in.masks: segment_same.masks
      other_masked.in.masks: segment_other.masks
sweep:
  # Each setting trained three times: new samples, initial weights and batch order; the
  # videos and the evaluation's pairs stay the same, so settings are compared paired.
  seeds: {values: [1, 2, 3], nodes: [sample, fcn, train]}
nodes:
  video:
    op: source.render
    params: {object: "${vars.object}", background: office, size: "${vars.size}", frames: 24, light_variation: 1.0, antialias: 2}
  segment:
    # The renderer's exact masks (the default needs no download); `--preset pretrained-masks`
    # takes them from the generic pretrained segmenter instead, as the paper did. With
    # `truth` wired either reports its IoU against the exact masks.
    op: segment.truth
    in: {frames: video.frames, truth: video.masks}
  flow:
    op: flow.farneback
    in: {frames: video.frames, masks: segment.masks}
    params: {masked: true, fb_check: true}
  chain:
    op: flow.compose
    in: {flow: flow.flow, valid: flow.valid, masks: segment.masks}
    params: {gaps: "${vars.flow_gaps}"}
  masked:
    op: frames.mask
    in: {frames: video.frames, masks: segment.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  sample:
    op: sample.pairs
    # background_non_matches: per match, non-matches drawn on B's background (here the blank
    # one), so that the background's descriptors keep away from the object's.
    in: {frames: masked.frames, masks: segment.masks, flow: chain.flow, valid: chain.valid}
    params: {matches: 2500, non_matches: 120, background_non_matches: 120}
  fcn:
    op: model.fcn
    # decoder: resize up-samples by nearest neighbour ×2 and a 3×3 convolution (no period-2
    # checkerboard in the descriptors); batchnorm is the paper's transposed convolutions.
    params: {encoder: resnet34, decoder: resize, dim: 16}
  loss:
    op: loss.contrastive
    # hard_negatives averages the non-match term over the non-matches still inside the
    # margin (Dense Object Nets) instead of over all of them (the paper's).
    params: {margin: 0.5, hard_negatives: true}
  train:
    op: train.fit
    # The held-out inputs are scored after every epoch (heldout.csv, and points on loss.png);
    # they do not change the training.
    in: {model: fcn.model, samples: sample.samples, loss: loss.loss,
         heldout_frames: val_masked.frames, heldout_matches: truth_val.matches, heldout_masks: val.masks}
    params: {epochs: 10, batch: 2, lr: 1.0e-4}
  # A validation video for watching training (neither trained on nor in the final tests).
  val:
    op: source.render
    params: {object: "${vars.object}", background: office, size: "${vars.size}", frames: 6, light_variation: 1.0, antialias: 2, seed: 103}
  val_masked:
    op: frames.mask
    in: {frames: val.frames, masks: val.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  truth_val:
    op: truth.matches
    in: {coords: val.coords}
    params: {pairs: random, count: 5, queries: 300}
  describe:
    op: model.describe
    in: {model: train.model, frames: masked.frames}
  write:
    op: io.write_descriptors
    # With `frames` wired it also writes figure.png: frames beside their descriptor images;
    # with `masks`, their colours come from a PCA of the object's descriptors.
    # `coords` adds the coordinate maps beside, for `descry view`'s ground-truth matches.
    in: {descriptors: describe.descriptors, frames: video.frames, masks: video.masks, coords: video.coords}

  # Held-out evaluation: same object, new trajectories and lighting.
  test_same:
    op: source.render
    params: {object: "${vars.object}", background: office, size: "${vars.size}", frames: 12, light_variation: 1.0, antialias: 2, seed: 101}
  test_other:
    op: source.render
    params: {object: "${vars.object}", background: clutter, size: "${vars.size}", frames: 12, light_variation: 1.0, antialias: 2, seed: 102}
  truth_same:
    op: truth.matches
    in: {coords: test_same.coords}
    params: {pairs: random, count: 10, queries: 500}
  truth_other:
    op: truth.matches
    in: {coords: test_other.coords}
    params: {pairs: random, count: 10, queries: 500}
  same_masked:
    op: frames.mask
    in: {frames: test_same.frames, masks: test_same.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  other_masked:
    op: frames.mask
    in: {frames: test_other.frames, masks: test_other.masks}
    params: {keep_background: "${vars.keep_background}", fill: "${vars.background_fill}"}
  describe_same:
    op: model.describe
    in: {model: train.model, frames: same_masked.frames}
  describe_other:
    op: model.describe
    in: {model: train.model, frames: other_masked.frames}
  eval_same:
    op: eval.correspondence
    in: {descriptors: describe_same.descriptors, matches: truth_same.matches, masks: test_same.masks}
    params: {label: "ours, same background"}
  eval_other:
    op: eval.correspondence
    in: {descriptors: describe_other.descriptors, matches: truth_other.matches, masks: test_other.masks}
    params: {label: "ours, other background"}
