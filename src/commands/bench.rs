//! `descry bench`: benchmarks that print figures (never assertions).

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use descry_operators::render::{Scene, SceneParams};

use crate::cli::BenchCommand;

/// Runs a benchmark and prints its table.
pub fn bench(command: BenchCommand) -> anyhow::Result<ExitCode> {
    match command {
        BenchCommand::Render { frames } => render(frames.max(2)),
    }
    Ok(ExitCode::SUCCESS)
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
