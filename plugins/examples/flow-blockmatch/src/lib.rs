//! An example descry plugin: `flow.blockmatch`, block-matching optical flow in pure Rust.
//! It has the ports of descry's flow family, so a graph swaps it in for `flow.farneback`
//! by editing one line (`graphs/flow-plugin.yaml`).
//!
//! Each `block`×`block` block of frame A is compared, by the sum of absolute grey-level
//! differences, with every block of B displaced by up to `radius` pixels; the best
//! displacement is refined to sub-pixel precision by a parabola through the neighbouring
//! costs, and pixels take the flow of their block. A pixel is valid when the backward
//! match of its block (B → A) returns within `fb_threshold` pixels and its target lies in
//! the image.

use descry_plugin::{export_plugin, Buffer, Op, Param, Port};

/// Block-matching flow.
pub struct BlockMatch;

#[derive(Clone, Copy)]
struct Settings {
    block: usize,
    radius: i64,
    fb_threshold: f32,
}

fn grey(b: &Buffer) -> Result<Vec<f32>, String> {
    let px = b.as_u8().ok_or("frames must be 8-bit")?;
    match b.channels {
        3 => Ok(px.chunks_exact(3).map(|c| 0.299 * c[0] as f32 + 0.587 * c[1] as f32 + 0.114 * c[2] as f32).collect()),
        1 => Ok(px.iter().map(|&v| v as f32).collect()),
        c => Err(format!("frames have {c} channels; expected 3 (RGB) or 1")),
    }
}

/// Best displacement of each block of `a` in `b`: `(dx, dy)` per block, row-major.
fn match_blocks(a: &[f32], b: &[f32], w: usize, h: usize, s: Settings) -> Vec<[f32; 2]> {
    let (bw, bh) = (w.div_ceil(s.block), h.div_ceil(s.block));
    let cost = |x0: usize, y0: usize, dx: i64, dy: i64| -> f32 {
        let mut sum = 0.0;
        let mut n = 0;
        for y in y0..(y0 + s.block).min(h) {
            for x in x0..(x0 + s.block).min(w) {
                let (xb, yb) = (x as i64 + dx, y as i64 + dy);
                if xb < 0 || yb < 0 || xb >= w as i64 || yb >= h as i64 {
                    continue;
                }
                sum += (a[y * w + x] - b[yb as usize * w + xb as usize]).abs();
                n += 1;
            }
        }
        if n * 2 < s.block * s.block {
            f32::INFINITY
        } else {
            sum / n as f32
        }
    };
    let mut out = Vec::with_capacity(bw * bh);
    for by in 0..bh {
        for bx in 0..bw {
            let (x0, y0) = (bx * s.block, by * s.block);
            let mut best = (f32::INFINITY, 0i64, 0i64);
            for dy in -s.radius..=s.radius {
                for dx in -s.radius..=s.radius {
                    let c = cost(x0, y0, dx, dy);
                    // Prefer the smaller displacement among equal costs (flat regions).
                    let tie = c == best.0 && dx * dx + dy * dy < best.1 * best.1 + best.2 * best.2;
                    if c < best.0 || tie {
                        best = (c, dx, dy);
                    }
                }
            }
            let (_, dx, dy) = best;
            let refine = |m: f32, z: f32, p: f32| {
                let d = m - 2.0 * z + p;
                if d > 1e-6 && m.is_finite() && p.is_finite() {
                    (0.5 * (m - p) / d).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let z = cost(x0, y0, dx, dy);
            let sx = refine(cost(x0, y0, dx - 1, dy), z, cost(x0, y0, dx + 1, dy));
            let sy = refine(cost(x0, y0, dx, dy - 1), z, cost(x0, y0, dx, dy + 1));
            out.push([dx as f32 + sx, dy as f32 + sy]);
        }
    }
    out
}

/// Dense flow A → B and its validity (255 = consistent, target in view).
fn flow(a: &[f32], b: &[f32], w: usize, h: usize, s: Settings) -> (Vec<f32>, Vec<u8>) {
    let forward = match_blocks(a, b, w, h, s);
    let backward = match_blocks(b, a, w, h, s);
    let bw = w.div_ceil(s.block);
    let mut field = Vec::with_capacity(w * h * 2);
    let mut valid = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let f = forward[(y / s.block) * bw + x / s.block];
            field.extend_from_slice(&f);
            let (tx, ty) = (x as f32 + f[0], y as f32 + f[1]);
            let inside = tx >= 0.0 && ty >= 0.0 && tx <= (w - 1) as f32 && ty <= (h - 1) as f32;
            let ok = inside && {
                let (ix, iy) = (tx.round() as usize, ty.round() as usize);
                let g = backward[(iy / s.block) * bw + ix / s.block];
                ((f[0] + g[0]).powi(2) + (f[1] + g[1]).powi(2)).sqrt() <= s.fb_threshold
            };
            valid.push(if ok { 255 } else { 0 });
        }
    }
    (field, valid)
}

fn param_u64(p: &serde_json::Value, name: &str) -> Result<u64, String> {
    p[name].as_u64().ok_or_else(|| format!("`{name}` must be a non-negative integer"))
}

impl Op for BlockMatch {
    fn name(&self) -> &str {
        "flow.blockmatch"
    }

    fn doc(&self) -> &str {
        "Block-matching optical flow (plugin example, pure Rust): the best sum of absolute differences per \
         block within a search radius, refined to sub-pixel by a parabola, with a forward-backward check for \
         validity. Masks are accepted for compatibility with the flow family and not used."
    }

    fn inputs(&self) -> Vec<Port> {
        vec![
            Port::new("frames", "frames", "the frames; flow is computed for each consecutive pair"),
            Port::optional("masks", "masks", "object masks (accepted, not used)"),
        ]
    }

    fn outputs(&self) -> Vec<Port> {
        vec![
            Port::new("flow", "flow", "flow from each frame to the next"),
            Port::optional("valid", "masks", "255 where the forward-backward check passed"),
        ]
    }

    fn params(&self) -> Vec<Param> {
        vec![
            Param::new("block", "u32", serde_json::json!(8), "Block side in pixels."),
            Param::new("radius", "u32", serde_json::json!(8), "Search radius in pixels."),
            Param::new(
                "fb_threshold",
                "f32",
                serde_json::json!(1.5),
                "Largest forward-backward distance of a valid pixel.",
            ),
        ]
    }

    fn run(&self, params: &serde_json::Value, inputs: &[Vec<Buffer>]) -> Result<Vec<Vec<Buffer>>, String> {
        let block = param_u64(params, "block")? as usize;
        let radius = param_u64(params, "radius")? as i64;
        let fb_threshold = params["fb_threshold"].as_f64().ok_or("`fb_threshold` must be a number")? as f32;
        if block == 0 || radius > 64 {
            return Err("`block` must be at least 1 and `radius` at most 64".into());
        }
        let s = Settings { block, radius, fb_threshold };
        let frames = &inputs[0];
        if frames.len() < 2 {
            return Err(format!("{} frames give no pair; give at least two", frames.len()));
        }
        let greys: Vec<Vec<f32>> = frames.iter().map(grey).collect::<Result<_, _>>()?;
        let (w, h) = (frames[0].width as usize, frames[0].height as usize);
        let mut fields = Vec::new();
        let mut valids = Vec::new();
        for k in 0..frames.len() - 1 {
            if (frames[k + 1].width as usize, frames[k + 1].height as usize) != (w, h) {
                return Err(format!("frame {} differs in size from frame {}", frames[k + 1].index, frames[0].index));
            }
            let (field, valid) = flow(&greys[k], &greys[k + 1], w, h, s);
            let mut f = Buffer::f32(w as u32, h as u32, 2, frames[k].index, field);
            f.index_to = frames[k + 1].index;
            fields.push(f);
            valids.push(Buffer::u8(w as u32, h as u32, 1, frames[k].index, valid));
        }
        Ok(vec![fields, valids])
    }
}

export_plugin!(BlockMatch);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_shift() {
        let (w, h) = (48usize, 40usize);
        let pattern = |x: i64, y: i64| (((x * 37 + y * 11) ^ (x * y)) % 251) as f32;
        let a: Vec<f32> = (0..h).flat_map(|y| (0..w).map(move |x| pattern(x as i64, y as i64))).collect();
        let b: Vec<f32> = (0..h).flat_map(|y| (0..w).map(move |x| pattern(x as i64 - 3, y as i64 + 2))).collect();
        let (field, valid) = flow(&a, &b, w, h, Settings { block: 8, radius: 5, fb_threshold: 1.0 });
        let centre = (20 * w + 24) * 2;
        assert_eq!((field[centre].round(), field[centre + 1].round()), (3.0, -2.0));
        assert_eq!(valid[20 * w + 24], 255);
    }
}
