//! The learning pipeline end to end at a tiny size: render → segment → flow → sample →
//! FCN → contrastive loss → train → describe → descriptor images.

mod common;

/// `graphs/train.yaml` at 64×48 on four frames (ResNet-18, two epochs, 10 non-matches per
/// match) into `run`, with further `--set` overrides. Its default gaps 1, 2, 4 and 8 give
/// five pairs of the four frames (3 + 2; gaps 4 and 8 leave the video): three steps of two
/// pairs an epoch.
fn tiny_training(run: &std::path::Path, sets: &[&str]) -> std::process::Output {
    let mut args = vec!["run", "graphs/train.yaml", "--no-progress", "--out", run.to_str().unwrap()];
    for set in [
        "vars.size=[64,48]",
        "video.params.frames=4",
        "fcn.params.encoder=resnet18",
        "train.params.epochs=2",
        "sample.params.non_matches=10",
    ]
    .iter()
    .chain(sets)
    {
        args.extend(["--set", set]);
    }
    common::run(&args)
}

#[test]
fn the_training_graph_runs_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = tiny_training(&run, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    let node = |id: &str| common::node(&record, id);
    assert_eq!(node("train")["outputs"]["model"], "resnet18 FCN, 16 channels, 6 training steps");
    assert_eq!(node("describe")["outputs"]["descriptors"], "4 descriptor images 64×48×16 (0.8 MiB)");
    let csv = std::fs::read_to_string(run.join("nodes/train/loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "a header and one row per step:\n{csv}");
    for line in csv.lines().skip(1) {
        let loss: f64 = line.split(',').nth(3).unwrap().parse().unwrap();
        assert!(loss.is_finite() && loss >= 0.0, "{line}");
    }
    let png = image::open(run.join("nodes/write/000002.png")).unwrap();
    assert_eq!((png.width(), png.height()), (64, 48));
    let npy = std::fs::read(run.join("nodes/write/000002.npy")).unwrap();
    assert!(String::from_utf8_lossy(&npy[..80]).contains("(48, 64, 16)"));

    // A checkpoint per epoch, the newest one kept by default. It records its architecture
    // and steps: model.fcn loads it with no other param, and refuses, in one sentence, one
    // that holds another network than the params ask for.
    let last = run.join("nodes/train/checkpoints/epoch-001.safetensors");
    assert!(!run.join("nodes/train/checkpoints/epoch-000.safetensors").exists() && last.exists());
    let describe = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{size: [64, 48], frames: 2}}}}\n  fcn: {{op: model.fcn, params: {{weights: {}}}}}\n  describe: {{op: model.describe, in: {{model: fcn.model, frames: video.frames}}}}\n  write: {{op: io.write_descriptors, in: {{descriptors: describe.descriptors}}}}\n",
        last.display()
    );
    let out = common::run_graph(tmp.path(), "reuse.yaml", &describe, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let reused = common::read_json(&tmp.path().join("reuse.yaml.run/run.json"));
    let model = &common::node(&reused, "fcn")["outputs"]["model"];
    assert_eq!(model, "resnet18 FCN, 16 channels, 6 training steps", "the file's network and steps");
    let matching = ["fcn.params.encoder=resnet18", "fcn.params.decoder=resize", "fcn.params.dim=16"];
    let out = common::run_graph(tmp.path(), "reuse.yaml", &describe, &matching);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let out = common::run_graph(tmp.path(), "reuse.yaml", &describe, &["fcn.params.dim=8"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("node `fcn` (model.fcn) failed") && text.contains("epoch-001.safetensors"), "{text}");
    assert!(
        text.contains("holds a resnet18 network (resize decoder) with 16 channels, and a resnet18 network (resize decoder) with 8 channels was asked for"),
        "{text}"
    );
    assert!(!text.contains("allow_partial"), "no burn internals: {text}");
    let out = common::run_graph(tmp.path(), "reuse.yaml", &describe, &["fcn.params.decoder=plain"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("and a resnet18 network (plain decoder) with 16 channels was asked for"), "{text}");
}

/// Training interrupted with Ctrl-C (SIGINT) and resumed with `--resume` gives exactly what an
/// uninterrupted run gives: the same loss log, weights and descriptors.
#[test]
fn an_interrupted_training_resumes_to_the_same_result() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = [
        "vars.size=[64,48]",
        "video.params.frames=6",
        "fcn.params.encoder=resnet18",
        "fcn.params.dim=8",
        "train.params.epochs=3",
        "sample.params.matches=300",
        "sample.params.non_matches=10",
        // Epoch 1, where the run is cut, trains on the second draw.
        "sample.params.draws=2",
    ];
    let args = |out: &std::path::Path| {
        let mut a: Vec<String> = vec!["run".into(), "graphs/train.yaml".into(), "--no-progress".into()];
        for s in sets {
            a.push("--set".into());
            a.push(s.into());
        }
        a.push("--out".into());
        a.push(out.display().to_string());
        a
    };
    let straight = tmp.path().join("straight");
    let out = common::descry().args(args(&straight)).current_dir(common::repo()).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));

    // Interrupt after the first epoch's checkpoint, while the second epoch trains.
    let cut = tmp.path().join("cut");
    let child = common::descry()
        .args(args(&cut))
        .current_dir(common::repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let first = cut.join("nodes/train/checkpoints/epoch-000.safetensors");
    let t0 = std::time::Instant::now();
    while !first.exists() {
        assert!(t0.elapsed().as_secs() < 600, "no checkpoint appeared");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("interrupted; continue with: descry run graphs/train.yaml"), "{text}");
    assert_eq!(common::read_json(&cut.join("run.json"))["status"], "interrupted");
    assert!(cut.join("nodes/train/resume/state.json").exists());
    assert!(!cut.join("nodes/train/checkpoints/epoch-002.safetensors").exists(), "training was really cut short");

    // Resuming with other settings is refused, naming the run directory.
    let mut other = args(&cut);
    let n = other.len();
    other.truncate(n - 2);
    other.extend(["--set".into(), "train.params.lr=0.01".into(), "--resume".into(), cut.display().to_string()]);
    let out = common::descry().args(&other).current_dir(common::repo()).output().unwrap();
    let text = common::text(&out);
    assert_ne!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("the graph differs from the one") && text.contains("cut"), "{text}");

    let mut resume = args(&cut);
    resume.truncate(n - 2);
    resume.extend(["--resume".into(), cut.display().to_string()]);
    let out = common::descry().args(&resume).current_dir(common::repo()).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&cut.join("run.json"));
    assert_eq!((record["status"].as_str(), record["resumed"].as_u64()), (Some("succeeded"), Some(1)));

    let read = |root: &std::path::Path, f: &str| std::fs::read(root.join(f)).unwrap();
    for f in [
        "nodes/train/loss.csv",
        "nodes/train/heldout.csv",
        "nodes/train/checkpoints/epoch-002.safetensors",
        "nodes/write/000004.npy",
    ] {
        assert!(read(&straight, f) == read(&cut, f), "{f} differs between the straight and the resumed run");
    }
    let png = image::open(cut.join("nodes/train/loss.png")).unwrap();
    assert_eq!((png.width(), png.height()), (800, 480));
}

/// A run extended with `--extend` (more epochs and sample draws) from an earlier, shorter
/// run's saved state gives exactly what an uninterrupted run of the longer graph gives; one
/// that differs in anything else is refused before a run directory is made.
#[test]
fn a_run_extended_with_more_epochs_matches_the_longer_run() {
    let tmp = tempfile::tempdir().unwrap();
    let args = |epochs: usize, extra: &[&str], out: &std::path::Path| {
        let mut a: Vec<String> = vec!["run".into(), "graphs/train.yaml".into(), "--no-progress".into()];
        let sets = [
            "vars.size=[64,48]".to_string(),
            "video.params.frames=6".into(),
            "fcn.params.encoder=resnet18".into(),
            "fcn.params.dim=8".into(),
            "sample.params.matches=300".into(),
            "sample.params.non_matches=10".into(),
            format!("train.params.epochs={epochs}"),
            format!("sample.params.draws={epochs}"),
        ];
        for s in sets.iter().map(String::as_str).chain(extra.iter().copied()) {
            a.extend(["--set".into(), s.into()]);
        }
        a.extend(["--out".into(), out.display().to_string()]);
        a
    };
    let run = |a: Vec<String>| common::descry().args(a).current_dir(common::repo()).output().unwrap();
    let (straight, short, long) = (tmp.path().join("straight"), tmp.path().join("short"), tmp.path().join("long"));
    for (epochs, out) in [(3, &straight), (2, &short)] {
        let done = run(args(epochs, &[], out));
        assert_eq!(done.status.code(), Some(0), "{}", common::text(&done));
    }

    let mut other = args(3, &["train.params.lr=0.01"], &long);
    other.extend(["--extend".into(), short.display().to_string()]);
    let refused = run(other);
    let text = common::text(&refused);
    assert_ne!(refused.status.code(), Some(0), "{text}");
    assert!(text.contains("no node of this graph can start from the state saved in"), "{text}");
    assert!(text.contains("node `train` differs in `lr` 0.0001 → 0.01"), "{text}");
    assert!(!long.exists(), "a refused extension makes no run directory");

    let mut extend = args(3, &[], &long);
    extend.extend(["--extend".into(), short.display().to_string()]);
    let out = run(extend);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("starting from the state the earlier run saved"), "{text}");
    assert!(text.contains("resuming training from saved state epoch=2"), "{text}");
    let record = common::read_json(&long.join("run.json"));
    assert_eq!(record["extended_from"].as_str(), Some(short.display().to_string().as_str()));
    let read = |root: &std::path::Path, f: &str| std::fs::read(root.join(f)).unwrap();
    for f in [
        "nodes/train/loss.csv",
        "nodes/train/heldout.csv",
        "nodes/train/checkpoints/epoch-002.safetensors",
        "nodes/write/000004.npy",
    ] {
        assert!(read(&straight, f) == read(&long, f), "{f} differs between the straight and the extended run");
    }
    assert!(read(&short, "nodes/train/loss.csv") != read(&long, "nodes/train/loss.csv"), "the earlier run is kept");

    // Resumed, the extended run still names the run it extended.
    let mut again = args(3, &[], &long);
    let n = again.len();
    again.truncate(n - 2);
    again.extend(["--resume".into(), long.display().to_string()]);
    let out = run(again);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&long.join("run.json"));
    assert_eq!(record["extended_from"].as_str(), Some(short.display().to_string().as_str()));
    assert_eq!(record["resumed"].as_u64(), Some(1));
    assert!(read(&straight, "nodes/train/loss.csv") == read(&long, "nodes/train/loss.csv"));
}

#[test]
fn resuming_needs_a_run_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let out = common::run(&["run", "graphs/train.yaml", "--resume", tmp.path().to_str().unwrap()]);
    let text = common::text(&out);
    assert_ne!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("holds no run to resume"), "{text}");
}

/// `loss.contrastive`'s softmax term trains beside the contrastive terms: loss.csv gains its
/// column (the term unweighted, at most about ln of B's pixel count at the start) and the
/// loss node's summary names it.
#[test]
fn the_softmax_term_is_trained_and_logged() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = tiny_training(&run, &["loss.params.softmax_weight=0.1", "loss.params.softmax_queries=32"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    let node = |id: &str| common::node(&record, id);
    let summary = node("loss")["outputs"]["loss"].as_str().unwrap().to_string();
    assert!(summary.contains("softmax over B × 0.1 (32 queries a pair, τ 0.1)"), "{summary}");
    let csv = std::fs::read_to_string(run.join("nodes/train/loss.csv")).unwrap();
    assert!(csv.starts_with("epoch,step,lr,loss,match_loss,non_match_loss,softmax_loss\n"), "{csv}");
    assert_eq!(csv.lines().count(), 7, "a header and one row per step:\n{csv}");
    for line in csv.lines().skip(1) {
        let f: Vec<f64> = line.split(',').skip(3).map(|v| v.parse().unwrap()).collect();
        let [total, matches, non_matches, softmax] = f[..] else { panic!("four loss columns: {line}") };
        assert!(softmax > 0.0 && softmax < 2.0 * (64.0f64 * 48.0).ln(), "{line}");
        let contrastive = matches + non_matches;
        assert!((total - contrastive - 0.1 * softmax).abs() < 1e-4, "the total adds the weighted term: {line}");
    }
}

/// A tiny training run on a rendered 64×48 video lowers the loss and, on a held-out video
/// (another trajectory), the false-positive percentile against the untrained network.
#[test]
fn tiny_training_lowers_loss_and_evaluation_error() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = common::run(&["run", "tests/graphs/train-eval.yaml", "--no-progress", "--out", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let csv = std::fs::read_to_string(run.join("nodes/train/loss.csv")).unwrap();
    let epoch_mean = |e: &str| {
        let v: Vec<f64> = csv
            .lines()
            .skip(1)
            .filter(|l| l.split(',').next() == Some(e))
            .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (first, last) = (epoch_mean("0"), epoch_mean("3"));
    assert!(last < 0.5 * first, "loss of the last epoch {last} vs the first {first}");
    let metrics = |node: &str| common::read_json(&run.join(format!("nodes/{node}/metrics.json")));
    let (before, after) = (metrics("eval_before"), metrics("eval_after"));
    let fp = |m: &serde_json::Value, k: &str| m["pooled"][k].as_f64().unwrap();
    assert_eq!(before["pooled"]["queries"], after["pooled"]["queries"], "the same queries");
    assert!(before["pooled"]["queries"].as_u64().unwrap() > 1000);
    for k in ["fp_image_mean", "fp_object_mean"] {
        assert!(fp(&after, k) < 0.9 * fp(&before, k), "{k}: trained {} vs untrained {}", fp(&after, k), fp(&before, k));
    }
    assert!(fp(&after, "pck_auc") > fp(&before, "pck_auc"));
    let rows = std::fs::read_to_string(run.join("nodes/eval_after/queries.csv")).unwrap().lines().count();
    assert_eq!(rows as u64, 1 + after["pooled"]["queries"].as_u64().unwrap());
    // The held-out matches, scored after every epoch: a row each, the last one what
    // eval.correspondence gives on the trained network, the first worse than it.
    let heldout = std::fs::read_to_string(run.join("nodes/train/heldout.csv")).unwrap();
    let lines: Vec<&str> = heldout.lines().collect();
    assert_eq!(lines[0], "epoch,step,fp_image,fp_object,median_px,pck3,pck5,pck10");
    assert_eq!(lines.len(), 5, "{heldout}");
    let column = |line: &str, k: usize| -> f64 { line.split(',').nth(k).unwrap().parse().unwrap() };
    let figures = &after["figures"];
    assert!((column(lines[4], 3) - figures["fp_object"].as_f64().unwrap()).abs() < 0.01, "{heldout}\n{figures}");
    assert!((column(lines[4], 4) - figures["median_px"].as_f64().unwrap()).abs() < 0.01, "{heldout}\n{figures}");
    assert!(column(lines[1], 3) > column(lines[4], 3), "{heldout}");
    assert!(run.join("nodes/train/heldout.png").is_file());
    // The loss plot carries the held-out points too (in the right axis' colours: the
    // fourth and fifth of the palette, after the three loss curves).
    let loss = image::open(run.join("nodes/train/loss.png")).unwrap().to_rgb8();
    let held = loss.pixels().filter(|p| p.0 == [214, 39, 40] || p.0 == [148, 103, 189]).count();
    assert!(held > 40, "held-out markers in loss.png ({held} pixels)");
}

/// `--backend` sets the backend of every training and inference node; a backend this build
/// lacks is refused before anything runs, at each node, with how to get it.
#[test]
fn a_missing_backend_is_refused_at_validation() {
    if cfg!(feature = "tch") {
        return;
    }
    let out = common::run(&["run", "graphs/train.yaml", "--backend", "tch", "--no-progress"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    for node in ["train", "describe", "describe_same", "describe_other"] {
        assert!(
            text.contains(&format!(
                "--set {node}.params.backend=tch: error: this descry was built without the `tch` feature"
            )),
            "{node}: {text}"
        );
    }
    let out = common::run(&["run", "graphs/train.yaml", "--set", "train.params.backend=cuda", "--no-progress"]);
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
}

/// `train.deeplab` on tiny renders raises the held-out IoU from the untrained start; its
/// checkpoint plugs into `segment.deeplab` in another graph; a missing or foreign
/// checkpoint is refused with a clear message.
#[test]
fn the_deeplab_segmenter_trains_and_plugs_in() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("train");
    let o = common::descry()
        .args(["run", "graphs/train-deeplab.yaml", "--no-progress", "--out", out.to_str().unwrap()])
        .args(["--set", "vars.size=[64,48]", "--set", "vars.frames=8", "--set", "train.params.epochs=3"])
        .current_dir(common::repo())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
    let iou = common::read_json(&out.join("nodes/train/iou.json"));
    let (before, after) = (iou["untrained_mean_iou"].as_f64().unwrap(), iou["trained_mean_iou"].as_f64().unwrap());
    assert!(after > before + 0.15, "training raises the held-out IoU: {before:.3} → {after:.3}");
    let csv = std::fs::read_to_string(out.join("nodes/train/loss.csv")).unwrap();
    assert!(csv.starts_with("epoch,step,loss\n") && csv.lines().count() > 5, "{csv}");

    let weights = out.join("nodes/train/segmenter.safetensors");
    let graph = |w: &std::path::Path| {
        format!(
            "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: figure, background: office, size: [64, 48], frames: 4, seed: 99}}}}\n  segment: {{op: segment.deeplab, in: {{frames: video.frames, truth: video.masks}}, params: {{weights: {}}}}}\n  write: {{op: io.write_masks, in: {{masks: segment.masks}}}}\n",
            w.display()
        )
    };
    let o = common::run_graph(tmp.path(), "use.yaml", &graph(&weights), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
    let iou = common::read_json(&tmp.path().join("use.yaml.run/nodes/segment/iou.json"));
    assert!(iou["mean_iou"].as_f64().unwrap() > 0.2, "{iou}");

    let o = common::run_graph(tmp.path(), "missing.yaml", &graph(&tmp.path().join("nope.safetensors")), &[]);
    let text = common::text(&o);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(text.contains("node `segment` (segment.deeplab) failed") && text.contains("does not exist"), "{text}");
    // A descriptor network's checkpoint is not a segmenter.
    let foreign = tmp.path().join("fcn.safetensors");
    let fcn = descry_operators::learn::fcn::Fcn::new(
        descry_operators::learn::fcn::Encoder::Resnet18,
        3,
        &burn::prelude::Device::flex(),
    );
    descry_operators::learn::checkpoint::save(&fcn, &foreign).unwrap();
    let o = common::run_graph(tmp.path(), "foreign.yaml", &graph(&foreign), &[]);
    let text = common::text(&o);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(text.contains("does not fit the DeepLab segmenter"), "{text}");
    // A segmenter with another encoder loads too: the checkpoint says which.
    let mobile = tmp.path().join("mobile.safetensors");
    let net = descry_operators::learn::deeplab::DeepLab::seeded(
        descry_operators::learn::fcn::Encoder::Mobilenetv2,
        &burn::prelude::Device::flex(),
        3,
    );
    descry_operators::learn::checkpoint::save_module(&net, &mobile).unwrap();
    let o = common::run_graph(tmp.path(), "mobile.yaml", &graph(&mobile), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
}

/// `train.flownet` on tiny renders lowers the endpoint error from the untrained start —
/// measured, in this CI-sized run, on one of its training videos (at 64×48 and 300 steps
/// the network does not yet generalise to new textures; graphs/train-flownet.yaml at its
/// own size measures that, see docs/operators.md); its `weights` output drives
/// `flow.flownet` in the same graph (scored by `eval.flow`), its checkpoint file drives it
/// in another graph; a missing or foreign checkpoint, no weights at all, and frames too
/// small are refused with clear messages.
#[test]
fn the_flow_network_trains_and_plugs_in() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("train");
    let o = common::descry()
        .args(["run", "graphs/train-flownet.yaml", "--no-progress", "--out", out.to_str().unwrap()])
        .args(["--set", "vars.size=[64,48]", "--set", "vars.frames=6", "--set", "train.params.epochs=20"])
        // The "held-out" video of this run is the training video drill_office_1.
        .args(["--set", "held_out.params={object: drill, background: office, size: [64, 48], frames: 6, rotation_speed: 8.0, translation_range: 1.0, depth_range: 0.2, light_variation: 1.0, seed: 22}"])
        .current_dir(common::repo())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
    let epe = common::read_json(&out.join("nodes/train/epe.json"));
    let (before, after) = (epe["untrained_epe"].as_f64().unwrap(), epe["trained_epe"].as_f64().unwrap());
    assert!(after < 0.7 * before, "training lowers the EPE on a training video: {before:.3} → {after:.3} px");
    let csv = std::fs::read_to_string(out.join("nodes/train/loss.csv")).unwrap();
    assert!(csv.starts_with("epoch,step,loss,epe\n") && csv.lines().count() > 5, "{csv}");
    let epoch_epe = |epoch: &str| {
        let v: Vec<f64> = csv
            .lines()
            .skip(1)
            .filter(|l| l.split(',').next() == Some(epoch))
            .map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap())
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (first, last) = (epoch_epe("0"), epoch_epe("19"));
    assert!(last < 0.7 * first, "the training EPE falls: epoch 0 {first:.3}, epoch 19 {last:.3} px");
    // The in-graph flow.flownet (wired weights) is scored like the classical flows.
    let m = common::read_json(&out.join("nodes/eval_flownet/metrics.json"));
    let trained = m["epe_object_over_pairs"]["mean"].as_f64().unwrap();
    assert!((trained - after).abs() < 0.01, "eval.flow {trained:.3} vs train.flownet's own {after:.3}");
    for node in ["eval_farneback", "eval_dis", "eval_tvl1"] {
        let m = common::read_json(&out.join(format!("nodes/{node}/metrics.json")));
        let zero = m["pooled_object"]["zero_flow_epe"].as_f64().unwrap();
        let epe = m["epe_object_over_pairs"]["mean"].as_f64().unwrap();
        assert!(epe.is_finite() && epe < zero, "{node}: EPE {epe:.3} px vs zero flow {zero:.3} px");
    }

    let weights = out.join("nodes/train/flownet.safetensors");
    let graph = |params: &str| {
        format!(
            "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: figure, background: office, size: [64, 48], frames: 3, seed: 99}}}}\n  flow: {{op: flow.flownet, in: {{frames: video.frames}}, params: {params}}}\n  eval: {{op: eval.flow, in: {{flow: flow.flow, truth: video.flow, valid: video.valid}}}}\n"
        )
    };
    let o = common::run_graph(tmp.path(), "use.yaml", &graph(&format!("{{weights: {}}}", weights.display())), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
    let m = common::read_json(&tmp.path().join("use.yaml.run/nodes/eval/metrics.json"));
    assert!(m["epe_valid_over_pairs"]["mean"].as_f64().unwrap().is_finite(), "{m}");

    let refused = |name: &str, params: String, expect: &[&str]| {
        let o = common::run_graph(tmp.path(), name, &graph(&params), &[]);
        let text = common::text(&o);
        assert_eq!(o.status.code(), Some(1), "{text}");
        assert!(text.contains("node `flow` (flow.flownet) failed"), "{text}");
        for e in expect {
            assert!(text.contains(e), "{name}: expected `{e}` in {text}");
        }
    };
    refused(
        "missing.yaml",
        format!("{{weights: {}}}", tmp.path().join("nope.safetensors").display()),
        &["does not exist"],
    );
    refused("none.yaml", "{}".into(), &["no weights for the FlowNet flow network", "train.flownet"]);
    let foreign = tmp.path().join("fcn.safetensors");
    let fcn = descry_operators::learn::fcn::Fcn::new(
        descry_operators::learn::fcn::Encoder::Resnet18,
        3,
        &burn::prelude::Device::flex(),
    );
    descry_operators::learn::checkpoint::save(&fcn, &foreign).unwrap();
    refused("foreign.yaml", format!("{{weights: {}}}", foreign.display()), &["does not fit the FlowNet flow network"]);
    let tiny = graph(&format!("{{weights: {}}}", weights.display())).replace("size: [64, 48]", "size: [12, 12]");
    let o = common::run_graph(tmp.path(), "tiny.yaml", &tiny, &[]);
    let text = common::text(&o);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(text.contains("12×12 are too small for the flow network"), "{text}");
}
