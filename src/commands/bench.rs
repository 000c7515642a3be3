//! `descry bench`: benchmarks that print figures (never assertions): `render`, `flow`,
//! `train` and `cache`. The developers' kernel and memory benchmarks are `cargo xtask
//! bench` (the `xtask/` crate).

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use descry_operators::render::{Scene, SceneParams};

use descry_graph::Registry;

use crate::cli::BenchCommand;

mod cache;
mod train;

/// Runs a benchmark and prints its table.
pub fn bench(registry: &Registry, command: BenchCommand) -> anyhow::Result<ExitCode> {
    match command {
        BenchCommand::Render { frames } => render(frames.max(2)),
        BenchCommand::Cache { epochs, size } => cache::run(epochs.max(1), size)?,
        BenchCommand::Flow { frames, onnx_model } => flow(registry, frames.max(3), onnx_model.as_deref())?,
        BenchCommand::Train { sizes, encoder, decoder, steps, warmup, torch_script, python, backends, json } => {
            let sizes = sizes.iter().map(|&[w, h]| (w as usize, h as usize)).collect();
            let backends =
                if backends.is_empty() { descry_operators::learn::backend::Backend::available() } else { backends };
            let b = train::TrainBench {
                sizes,
                encoder,
                decoder,
                steps: steps.max(1),
                warmup,
                torch_script,
                python,
                backends,
                json,
            };
            train::run(registry, &b)?
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The last line of a child process's output that is a JSON object (the line the training
/// benchmark and the PyTorch reference print their figures on).
fn last_json_line(stdout: &str) -> Option<&str> {
    stdout.lines().rev().find(|l| l.starts_with('{'))
}

/// Runs a graph given as text in `run_dir` and returns its report, failed nodes included.
fn run_graph_in(
    registry: &Registry,
    yaml: &str,
    threads: usize,
    run_dir: &Path,
) -> anyhow::Result<descry_graph::RunReport> {
    let mut loaded = descry_graph::load_str(Path::new("bench.yaml"), yaml, &[]);
    let spec =
        loaded.spec.take().ok_or_else(|| anyhow::anyhow!("{}", loaded.sources.render_all(&loaded.diagnostics)))?;
    let plan = descry_graph::validate(spec, registry, &mut loaded.diagnostics)
        .ok_or_else(|| anyhow::anyhow!("{}", loaded.sources.render_all(&loaded.diagnostics)))?;
    let opts = descry_graph::RunOptions::new(threads, run_dir.to_path_buf());
    Ok(descry_graph::execute(&plan, &opts)?)
}

/// Runs a graph given as text in a temporary folder; a failed node is an error.
fn run_graph(registry: &Registry, yaml: &str, threads: usize) -> anyhow::Result<descry_graph::RunReport> {
    let dir = tempfile::tempdir()?;
    let report = run_graph_in(registry, yaml, threads, dir.path())?;
    if let Some(f) = report.failures().next() {
        anyhow::bail!("node `{}` failed: {}", f.id, f.error.clone().unwrap_or_default());
    }
    Ok(report)
}

fn wall(report: &descry_graph::RunReport, id: &str) -> f64 {
    report.nodes.iter().find(|n| n.id == id).and_then(|n| n.wall_ms).unwrap_or(f64::NAN)
}

/// Flow operators on rendered videos with exact flow: accuracy, speed, overhead, scaling.
fn flow(registry: &Registry, frames: usize, onnx: Option<&Path>) -> anyhow::Result<()> {
    use descry_operators::flow::endpoint_error;
    let ops = ["flow.farneback", "flow.dis", "flow.tvl1", "flow.deepflow"];
    println!("descry bench flow: rendered videos of {frames} frames (exact flow), pairs of consecutive frames");
    println!("EPE in pixels over all pixels / over visible object pixels; ms per pair on 1 thread (forward flow only)");
    println!("{:<15} {:>8} {:>8} {:>10} {:>10} {:>10}", "operator", "object", "size", "EPE all", "EPE obj", "ms/pair");
    for size in [[320u32, 240], [640, 480]] {
        for object in ["drill", "figure"] {
            let p = SceneParams { object: object.into(), size, frames, ..SceneParams::default() };
            let scene = Scene::build(&p, 1, Path::new("."))?;
            let truth = scene.render_all(true, 16, &|| {}, &|| false).unwrap_or_default();
            for op in ops {
                let yaml = format!(
                    "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: {object}, size: [{}, {}], frames: {frames}, seed: 1}}}}\n  flow: {{op: {op}, in: {{frames: video.frames}}, params: {{fb_check: false}}}}\n  keep: {{op: truth.matches, in: {{coords: video.coords}}, params: {{queries: 1}}}}\n",
                    size[0], size[1]
                );
                let report = run_graph(registry, &yaml, 1)?;
                let ms = wall(&report, "flow") / (frames - 1) as f64;
                // The same flow again, in process, to compare with the exact one.
                let est = estimate(registry, op, &truth)?;
                let (mut all, mut obj, mut n_obj) = (0.0, 0.0, 0);
                for (t, f) in truth.iter().take(frames - 1).enumerate() {
                    let (gt, valid) = f.flow.as_ref().expect("flow rendered");
                    all += endpoint_error(&est[t], gt, None).unwrap_or(f64::NAN);
                    let vis = image::GrayImage::from_fn(gt.width, gt.height, |x, y| {
                        image::Luma([if f.mask.get_pixel(x, y).0[0] > 127 && valid.get_pixel(x, y).0[0] > 127 {
                            255
                        } else {
                            0
                        }])
                    });
                    if let Some(e) = endpoint_error(&est[t], gt, Some(&vis)) {
                        obj += e;
                        n_obj += 1;
                    }
                }
                let pairs = (frames - 1) as f64;
                println!(
                    "{:<15} {:>8} {:>8} {:>10.3} {:>10.3} {:>10.1}",
                    op,
                    object,
                    format!("{}×{}", size[0], size[1]),
                    all / pairs,
                    obj / n_obj.max(1) as f64,
                    ms
                );
            }
        }
    }
    overhead_and_scaling(registry, frames)?;
    segmenters(registry, frames.max(60), onnx)?;
    Ok(())
}

/// Forward flow of every consecutive pair of rendered frames, through the operator.
fn estimate(
    registry: &Registry,
    op: &str,
    frames: &[descry_operators::render::RenderedFrame],
) -> anyhow::Result<Vec<descry_operators::types::FlowField>> {
    use descry_operators::types::{FlowSeq, Frame, FrameSeq};
    let op = registry.get(op).ok_or_else(|| anyhow::anyhow!("no operator {op}"))?;
    let bound = op.bind(&serde_json::json!({"fb_check": false})).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let seq = FrameSeq {
        frames: frames
            .iter()
            .enumerate()
            .map(|(i, f)| Frame { index: i, image: std::sync::Arc::new(f.rgb.clone()), split: None })
            .collect(),
        fps: None,
        info: Default::default(),
    };
    let spec = op.spec();
    let inputs = descry_graph::Inputs::new(&spec.inputs, vec![Some(descry_graph::Value::new(seq)), None]);
    let (cancel, hub, dir) =
        (std::sync::atomic::AtomicBool::new(false), descry_graph::ProgressHub::hidden(), tempfile::tempdir()?);
    let ctx = descry_graph::NodeContext::new("bench", 1, Path::new("."), dir.path().join("n"), &cancel, &hub);
    let mut out = bound.run(&inputs, &ctx).map_err(|e| anyhow::anyhow!("{e}"))?;
    let flow = out.take("flow").ok_or_else(|| anyhow::anyhow!("no flow"))?;
    Ok(flow.get::<FlowSeq>().map(|f| f.fields.iter().map(|x| x.as_ref().clone()).collect()).unwrap_or_default())
}

/// Farnebäck through the graph vs direct OpenCV calls on the same frames; 1 vs 2 threads.
fn overhead_and_scaling(registry: &Registry, frames: usize) -> anyhow::Result<()> {
    use opencv::prelude::*;
    let frames = frames.max(24);
    let (w, h) = (320u32, 240u32);
    let p = SceneParams { object: "figure".into(), size: [w, h], frames, ..SceneParams::default() };
    let scene = Scene::build(&p, 1, Path::new("."))?;
    let images: Vec<image::RgbImage> = (0..frames).map(|t| scene.render_frame(t, false).rgb).collect();
    let yaml = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: figure, size: [{w}, {h}], frames: {frames}, seed: 1}}}}\n  flow: {{op: flow.farneback, in: {{frames: video.frames}}, params: {{fb_check: false}}}}\n  keep: {{op: truth.matches, in: {{coords: video.coords}}, params: {{queries: 1}}}}\n"
    );
    opencv::core::set_num_threads(1)?;
    let direct_once = || -> anyhow::Result<f64> {
        let start = Instant::now();
        let mut grays = Vec::new();
        for img in &images {
            let src =
                opencv::core::Mat::new_rows_cols_with_bytes::<opencv::core::Vec3b>(h as i32, w as i32, img.as_raw())?;
            let mut g = opencv::core::Mat::default();
            opencv::imgproc::cvt_color_def(&src, &mut g, opencv::imgproc::COLOR_RGB2GRAY)?;
            grays.push(g);
        }
        for pair in grays.windows(2) {
            let mut flow = opencv::core::Mat::default();
            opencv::video::calc_optical_flow_farneback(&pair[0], &pair[1], &mut flow, 0.5, 5, 15, 3, 5, 1.1, 0)?;
            let _: &[opencv::core::Vec2f] = flow.data_typed()?;
        }
        Ok(start.elapsed().as_secs_f64() * 1e3)
    };
    // Interleaved rounds, best of each: this machine's background load only adds time.
    let (mut direct, mut graph_1, mut graph_2) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..5 {
        direct = direct.min(direct_once()?);
        graph_1 = graph_1.min(wall(&run_graph(registry, &yaml, 1)?, "flow"));
        graph_2 = graph_2.min(wall(&run_graph(registry, &yaml, 2)?, "flow"));
    }
    println!();
    println!("flow.farneback over {frames} frames at {w}×{h} (best of 5 interleaved rounds):");
    println!("  direct OpenCV calls       {direct:8.1} ms");
    println!("  through the graph, 1 thr  {graph_1:8.1} ms   overhead {:+.1} %", 100.0 * (graph_1 / direct - 1.0));
    println!("  through the graph, 2 thr  {graph_2:8.1} ms   speed-up {:.2}× (target ≥ 1.8×)", graph_1 / graph_2);
    Ok(())
}

/// Mean IoU of the segmenters against rendered masks.
fn segmenters(registry: &Registry, frames: usize, onnx: Option<&Path>) -> anyhow::Result<()> {
    println!();
    println!("segmenters, mean IoU against exact masks ({frames}-frame videos at 320×240):");
    let mut ops = vec![("segment.truth", String::new()), ("segment.motion", String::new())];
    if let Some(m) = onnx {
        ops.push(("segment.onnx", format!(", params: {{model: {}}}", m.display())));
    }
    for (object, background) in [("drill", "office"), ("drill", "clutter"), ("figure", "office"), ("figure", "clutter")]
    {
        let mut line = format!("  {object:<7} {background:<8}");
        for (op, params) in &ops {
            let yaml = format!(
                "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: {object}, background: {background}, size: [320, 240], frames: {frames}, seed: 3}}}}\n  seg: {{op: {op}, in: {{frames: video.frames, truth: video.masks}}{params}}}\n  iou: {{op: io.write_masks, in: {{masks: seg.masks}}}}\n"
            );
            let dir = tempfile::tempdir()?;
            let report = run_graph_in(registry, &yaml, 2, &dir.path().join("run"))?;
            let iou = if op == &"segment.truth" {
                1.0
            } else {
                let text = std::fs::read_to_string(dir.path().join("run/nodes/seg/iou.json")).unwrap_or_default();
                serde_json::from_str::<serde_json::Value>(&text)
                    .ok()
                    .and_then(|v| v["mean_iou"].as_f64())
                    .unwrap_or(f64::NAN)
            };
            let ok = report.succeeded();
            line.push_str(&format!("  {op} {}", if ok { format!("{iou:.3}") } else { "failed".into() }));
        }
        println!("{line}");
    }
    Ok(())
}

/// Frames per second of `source.render`'s work (image + mask + coords + flow + validity),
/// through the same `Scene::render_all` the operator uses.
fn render(frames: usize) {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!(
        "descry bench render: {frames} frames per measurement (best of 3), full ground truth, {cores} cores available"
    );
    println!(
        "{:<8} {:>9} {:>9} {:>10} {:>10} {:>8}",
        "object", "triangles", "size", "1 thread", "2 threads", "speed-up"
    );
    let cases: [(&str, u32); 3] = [("drill", 1), ("figure", 1), ("sphere", 5)];
    for size in [[320u32, 240], [640, 480]] {
        for (object, detail) in cases {
            let p = SceneParams { object: object.into(), size, frames, detail, ..SceneParams::default() };
            let scene = match Scene::build(&p, 1, Path::new(".")) {
                Ok(s) => s,
                Err(e) => {
                    println!("{object}: {e}");
                    continue;
                }
            };
            let fps = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
                pool.install(|| {
                    let _ = scene.render(0);
                    // Best of three: the machine's other load only ever slows a run down.
                    (0..3)
                        .map(|_| {
                            let start = Instant::now();
                            let done = scene.render_all(true, 16, &|| {}, &|| false).map_or(0, |f| f.len());
                            done as f64 / start.elapsed().as_secs_f64()
                        })
                        .fold(0.0, f64::max)
                })
            };
            let (one, two) = (fps(1), fps(2));
            println!(
                "{:<8} {:>9} {:>9} {:>10.1} {:>10.1} {:>7.2}×",
                object,
                scene.mesh.triangles.len(),
                format!("{}×{}", size[0], size[1]),
                one,
                two,
                two / one
            );
        }
    }
    println!("frames/s; target: ≥ 60 at 640×480 with ~20k triangles on 2 cores, near-linear scaling");
    correspondence_speed();
}

/// Queries per second of the ground-truth correspondence search between two frames.
fn correspondence_speed() {
    let p = SceneParams { object: "figure".into(), size: [640, 480], frames: 8, ..SceneParams::default() };
    let Ok(scene) = Scene::build(&p, 1, Path::new(".")) else { return };
    let (a, b) = (scene.render_frame(0, false), scene.render_frame(7, false));
    let queries: Vec<[u32; 2]> =
        (0..480).flat_map(|y| (0..640).map(move |x| [x, y])).filter(|&[x, y]| a.coords.get(x, y).is_some()).collect();
    let start = Instant::now();
    let found = descry_operators::truth::correspondences(&a.coords, &b.coords, &queries, 1.5);
    let secs = start.elapsed().as_secs_f64();
    let visible = found.iter().filter(|m| m.is_some()).count();
    println!(
        "truth.matches: {} object pixels of a 640×480 pair (frames 0 and 7) in {:.1} ms, {:.2} M queries/s, {visible} visible in B",
        queries.len(),
        secs * 1e3,
        queries.len() as f64 / secs / 1e6
    );
}
