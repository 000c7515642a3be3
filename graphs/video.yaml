# Your own video in: the paper's real-footage pipeline with no ground truth. A clip of an
# object (a hand-held camera is fine) → frames at `vars.fps`, resized to `vars.size` → the
# dominant object's masks from a generic pretrained segmenter (IS-Net: run
# scripts/fetch-isnet.sh once) → Farnebäck flow on the masked frames → matches and
# non-matches → a ResNet-34 FCN trained with the contrastive loss → descriptors of every
# frame → PNGs of the descriptor images (colours from a PCA of the object's descriptors),
# figure.png (frames above their descriptor images) and tracking.mp4 (a patch of points
# followed through the clip by nearest descriptor). Quality without ground truth: the
# frames from `vars.train_end` on are never trained on; on them, matches from
# forward–backward-checked flow (truth.flow) score the descriptors and dense SIFT alike
# (results.md: false-positive percentile and where the best match lands), and the tracked
# patch's cycle error A→B→A.
#   scripts/fetch-isnet.sh
#   descry run graphs/video.yaml --set vars.video=clip.mp4
# A segmenter swaps in one line, e.g. for a static camera and a moving object:
#   --set segment.op=segment.motion --set "segment.in={frames: video.frames}" --set "segment.params={}"
version: 1
name: video
seed: 1
vars:
  # The clip (anything FFMPEG decodes), relative to this file.
  video: ../data/clip.mp4
  # Frames kept per second of video, their size, and the time range in seconds.
  fps: 5
  size: [320, 240]
  start: 0.0
  end: null
  # The segmenter's model (scripts/fetch-isnet.sh SIZE writes isnet-SIZE.onnx) and its input
  # size, which must be the one the model was written for: 512 finds the object far more
  # often than 320 at about twice the time a frame.
  segmenter: ../data/models/isnet-512.onnx
  segmenter_input: [512, 512]
  # Frames before this position train; the rest are held out for the quality check.
  train_end: 40
  # Training epochs.
  epochs: 10
nodes:
  video:
    op: source.video
    params: {path: "${vars.video}", fps: "${vars.fps}", resize: "${vars.size}", start: "${vars.start}", end: "${vars.end}"}
  segment:
    op: segment.onnx
    in: {frames: video.frames}
    # IS-Net's normalisation: (v - 128) / 256 per channel.
    params: {model: "${vars.segmenter}", input_size: "${vars.segmenter_input}", mean: [128, 128, 128], std: [256, 256, 256]}
  train_frames:
    op: frames.select
    in: {frames: video.frames}
    params: {end: "${vars.train_end}"}
  flow:
    op: flow.farneback
    in: {frames: train_frames.frames, masks: segment.masks}
    params: {masked: true, fb_check: true}
  sample:
    op: sample.pairs
    in: {frames: train_frames.frames, masks: segment.masks, flow: flow.flow, valid: flow.valid}
    params: {matches: 2500, non_matches: 120}
  fcn:
    op: model.fcn
    params: {encoder: resnet34, decoder: resize, dim: 16}
  loss:
    op: loss.contrastive
    params: {margin: 0.5, hard_negatives: true}
  train:
    op: train.fit
    in: {model: fcn.model, samples: sample.samples, loss: loss.loss}
    params: {epochs: "${vars.epochs}", batch: 2, lr: 1.0e-4}
  describe:
    op: model.describe
    in: {model: train.model, frames: video.frames}
  write:
    op: io.write_descriptors
    in: {descriptors: describe.descriptors, frames: video.frames, masks: segment.masks}
    params: {npy: false}
  track:
    op: eval.track
    in: {frames: video.frames, descriptors: describe.descriptors, masks: segment.masks}
    # A patch on the object in the first frame, found in every other frame; its cycle error
    # (A→B→A by nearest descriptor) goes into results.md.
    params: {tags: {method: ours, object: the clip}}

  # Quality without ground truth, on the held-out frames.
  heldout:
    op: frames.select
    in: {frames: video.frames}
    params: {start: "${vars.train_end}"}
  heldout_flow:
    op: flow.farneback
    in: {frames: heldout.frames, masks: segment.masks}
    params: {masked: true, fb_check: true}
  proxy:
    op: truth.flow
    in: {flow: heldout_flow.flow, valid: heldout_flow.valid, masks: segment.masks}
  sift:
    op: baseline.dense_sift
    in: {frames: video.frames, matches: [proxy.matches]}
  e_ours:
    op: eval.correspondence
    in: {descriptors: describe.descriptors, matches: proxy.matches, masks: segment.masks}
    params: {tags: {test: video, method: ours, object: held-out frames}}
  e_sift:
    op: eval.correspondence
    in: {descriptors: sift.descriptors, matches: proxy.matches, masks: segment.masks}
    params: {tags: {test: video, method: SIFT, object: held-out frames}}
  results:
    op: report.paper
    in: {evals: [e_ours.eval, e_sift.eval], tracks: [track.track]}
    params: {title: "Descriptors learned from a video, checked on its held-out frames against flow matches (no ground truth)"}
