//! `descry view RUN_DIR`: a correspondence viewer served on 127.0.0.1 by a small built-in
//! HTTP server. The page picks two frames of a described video, shows each frame beside
//! its descriptor image, and on a click in A shows B's heatmap of descriptor distance, the
//! best match (descry's own nearest neighbour), the ground-truth match where coordinate
//! maps exist, and where B's best match maps back to in A. Descriptors travel as float16,
//! one frame at a time, so a 640×480 run with many frames stays responsive.

mod catalog;
mod http;

use std::net::{TcpListener, TcpStream};
use std::path::Path;

use catalog::{f16_bits, f16_value, Catalog};

/// The page (HTML, CSS and script in one file; it asks the server for everything else).
const PAGE: &str = include_str!("page.html");

/// Serves run `run` on 127.0.0.1:`port` (0: any free port) until interrupted; prints the
/// address first.
pub fn view(run: &Path, port: u16) -> anyhow::Result<()> {
    let mut catalog = Catalog::open(run)?;
    let listener = TcpListener::bind(("127.0.0.1", port))
        .map_err(|e| anyhow::anyhow!("cannot listen on 127.0.0.1:{port}: {e}; pick another with --port"))?;
    let addr = listener.local_addr()?;
    let videos: Vec<String> = catalog
        .videos
        .iter()
        .map(|v| format!("{} ({} frames {}×{})", v.node, v.indices.len(), v.width, v.height))
        .collect();
    println!("viewing {} at http://{addr}/ — {}; Ctrl-C stops", run.display(), videos.join(", "));
    use std::io::Write as _;
    std::io::stdout().flush()?;
    for stream in listener.incoming() {
        let Ok(mut stream) = stream else { continue };
        if let Err(e) = serve(&mut catalog, &mut stream) {
            tracing::debug!("viewer connection: {e}");
        }
    }
    Ok(())
}

fn serve(catalog: &mut Catalog, stream: &mut TcpStream) -> std::io::Result<()> {
    let Some(req) = http::read(stream)? else {
        return http::respond(stream, 400, "text/plain", b"only GET requests", &[]);
    };
    match route(catalog, &req) {
        Ok((ctype, body, headers)) => http::respond(stream, 200, ctype, &body, &headers),
        Err(e) => {
            let body = serde_json::json!({"error": format!("{e:#}")}).to_string();
            http::respond(stream, 400, "application/json", body.as_bytes(), &[])
        }
    }
}

type Reply = (&'static str, Vec<u8>, Vec<(&'static str, String)>);

fn json(v: serde_json::Value) -> Reply {
    ("application/json", v.to_string().into_bytes(), Vec::new())
}

fn route(catalog: &mut Catalog, req: &http::Request) -> anyhow::Result<Reply> {
    match req.path.as_str() {
        "/" | "/index.html" => Ok(("text/html; charset=utf-8", PAGE.as_bytes().to_vec(), Vec::new())),
        "/api/videos" => Ok(json(serde_json::json!({
            "run": catalog.run.display().to_string(),
            "videos": catalog.videos.iter().map(|v| serde_json::json!({
                "node": v.node, "indices": v.indices, "width": v.width, "height": v.height, "dim": v.dim,
                "no_truth": v.no_truth,
            })).collect::<Vec<_>>(),
        }))),
        "/api/frame" => match catalog.frame_png(req.number("v")?, req.number("i")?)? {
            Some(png) => Ok(("image/png", png, Vec::new())),
            None => anyhow::bail!("the run keeps no image of this frame (no dataset folder, no beside/ images)"),
        },
        "/api/colour" => Ok(("image/png", catalog.colour_png(req.number("v")?, req.number("i")?)?, Vec::new())),
        "/api/descriptors" => {
            let map = catalog.descriptors(req.number("v")?, req.number("i")?)?;
            let values = map.values.to_f32();
            let mut worst = 0.0f32;
            let mut body = Vec::with_capacity(values.len() * 2);
            for &x in values.iter() {
                let h = f16_bits(x);
                worst = worst.max((f16_value(h) - x).abs());
                body.extend_from_slice(&h.to_le_bytes());
            }
            Ok(("application/octet-stream", body, vec![("X-Float16-Error", format!("{worst:e}"))]))
        }
        "/api/match" => {
            let (v, a, b) = (req.number("v")?, req.number("a")?, req.number("b")?);
            let p = [req.number("x")? as u32, req.number("y")? as u32];
            let best = catalog.best_match(v, a, b, p)?;
            let back = catalog.best_match(v, b, a, best)?;
            let (truth, no_truth) = match catalog.truth(v, a, b, p) {
                Ok(t) => (t, None),
                Err(e) => (None, Some(e.to_string())),
            };
            Ok(json(serde_json::json!({"query": p, "best": best, "back": back, "truth": truth, "no_truth": no_truth})))
        }
        other => anyhow::bail!("no such page `{other}`"),
    }
}
