//! An example descry plugin: `segment.colour`, a segmenter for a dominant object in front
//! of a background that fills the image border. It has the ports of descry's segmentation
//! family (`frames`, optional `truth` → `masks`), so a graph swaps it in for
//! `segment.motion` by editing one line (`graphs/segment-plugin.yaml`).
//!
//! The background colours are the border pixels (a `border`-pixel frame); a pixel is
//! foreground when its colour is farther than `threshold` (Euclidean, 0–441) from the
//! nearest of `k` background colours (k-means on the border, seeded deterministically).
//! The largest 4-connected foreground component is kept and its holes are filled.

use descry_plugin::{export_plugin, Buffer, Op, Param, Port};

/// Colour-distance segmentation.
pub struct SegmentColour;

fn kmeans(points: &[[f32; 3]], k: usize) -> Vec<[f32; 3]> {
    let k = k.clamp(1, points.len().max(1));
    let mut centres: Vec<[f32; 3]> = (0..k).map(|i| points[i * points.len() / k]).collect();
    for _ in 0..10 {
        let mut sums = vec![[0f32; 4]; k];
        for p in points {
            let j = nearest(&centres, p).0;
            for c in 0..3 {
                sums[j][c] += p[c];
            }
            sums[j][3] += 1.0;
        }
        for (c, s) in centres.iter_mut().zip(&sums) {
            if s[3] > 0.0 {
                *c = [s[0] / s[3], s[1] / s[3], s[2] / s[3]];
            }
        }
    }
    centres
}

fn nearest(centres: &[[f32; 3]], p: &[f32; 3]) -> (usize, f32) {
    centres
        .iter()
        .enumerate()
        .map(|(j, c)| (j, ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2)).sqrt()))
        .fold((0, f32::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
}

/// Keeps the largest 4-connected component of `fg` and fills its holes (background
/// regions not connected to the border).
fn clean(fg: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut label = vec![0u32; w * h];
    let mut best = (0u32, 0usize);
    let mut next = 0;
    for start in 0..w * h {
        if !fg[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        let mut stack = vec![start];
        label[start] = next;
        let mut size = 0;
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = (i % w, i / w);
            let mut push = |j: usize| {
                if fg[j] && label[j] == 0 {
                    label[j] = next;
                    stack.push(j);
                }
            };
            if x > 0 {
                push(i - 1);
            }
            if x + 1 < w {
                push(i + 1);
            }
            if y > 0 {
                push(i - w);
            }
            if y + 1 < h {
                push(i + w);
            }
        }
        if size > best.1 {
            best = (next, size);
        }
    }
    let object: Vec<bool> = label.iter().map(|&l| l == best.0 && l != 0).collect();
    // Background reachable from the border stays background; everything else is object.
    let mut outside = vec![false; w * h];
    let mut stack: Vec<usize> =
        (0..w * h).filter(|&i| (i % w == 0 || i % w == w - 1 || i / w == 0 || i / w == h - 1) && !object[i]).collect();
    for &i in &stack {
        outside[i] = true;
    }
    while let Some(i) = stack.pop() {
        let (x, y) = (i % w, i / w);
        for (ok, j) in [(x > 0, i.wrapping_sub(1)), (x + 1 < w, i + 1), (y > 0, i.wrapping_sub(w)), (y + 1 < h, i + w)]
        {
            if ok && !object[j] && !outside[j] {
                outside[j] = true;
                stack.push(j);
            }
        }
    }
    outside.iter().map(|&o| !o).collect()
}

/// The mask of one RGB frame.
fn segment(rgb: &[u8], w: usize, h: usize, border: usize, k: usize, threshold: f32) -> Vec<u8> {
    let px = |i: usize| [rgb[3 * i] as f32, rgb[3 * i + 1] as f32, rgb[3 * i + 2] as f32];
    let b = border.min(w / 2).min(h / 2).max(1);
    let ring: Vec<[f32; 3]> =
        (0..w * h).filter(|&i| i % w < b || i % w >= w - b || i / w < b || i / w >= h - b).map(px).collect();
    let centres = kmeans(&ring, k);
    let fg: Vec<bool> = (0..w * h).map(|i| nearest(&centres, &px(i)).1 > threshold).collect();
    clean(&fg, w, h).iter().map(|&f| if f { 255 } else { 0 }).collect()
}

impl Op for SegmentColour {
    fn name(&self) -> &str {
        "segment.colour"
    }

    fn doc(&self) -> &str {
        "Foreground by colour (plugin example, pure Rust): pixels farther than `threshold` from every one of \
         `k` background colours learnt (k-means) from the image border; the largest component, holes filled. \
         For an object in front of a background that reaches the image border."
    }

    fn inputs(&self) -> Vec<Port> {
        vec![
            Port::new("frames", "frames", "the frames to segment"),
            Port::optional("truth", "masks", "ground-truth masks (accepted for the family's ports, not used)"),
        ]
    }

    fn outputs(&self) -> Vec<Port> {
        vec![Port::new("masks", "masks", "one mask per frame (255 = object)")]
    }

    fn params(&self) -> Vec<Param> {
        vec![
            Param::new(
                "threshold",
                "f32",
                serde_json::json!(40.0),
                "Colour distance (0–441) beyond which a pixel is foreground.",
            ),
            Param::new("k", "u32", serde_json::json!(6), "Background colours learnt from the border."),
            Param::new(
                "border",
                "u32",
                serde_json::json!(4),
                "Width in pixels of the border the background is learnt from.",
            ),
        ]
    }

    fn run(&self, params: &serde_json::Value, inputs: &[Vec<Buffer>]) -> Result<Vec<Vec<Buffer>>, String> {
        let threshold = params["threshold"].as_f64().ok_or("`threshold` must be a number")? as f32;
        let k = params["k"].as_u64().filter(|&k| k >= 1).ok_or("`k` must be at least 1")? as usize;
        let border = params["border"].as_u64().filter(|&b| b >= 1).ok_or("`border` must be at least 1")? as usize;
        let masks = inputs[0]
            .iter()
            .map(|f| {
                let rgb = f.as_u8().filter(|_| f.channels == 3).ok_or("frames must be 8-bit RGB")?;
                let (w, h) = (f.width as usize, f.height as usize);
                Ok(Buffer::u8(f.width, f.height, 1, f.index, segment(rgb, w, h, border, k, threshold)))
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(vec![masks])
    }
}

export_plugin!(SegmentColour);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_square_on_a_two_colour_background_and_fills_its_hole() {
        let (w, h) = (40usize, 30usize);
        let mut rgb = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let inside = (10..30).contains(&x) && (8..22).contains(&y);
                let hole = (18..22).contains(&x) && (13..17).contains(&y);
                let c = if inside && !hole {
                    [250, 40, 40]
                } else if x < 20 {
                    [20, 20, 200]
                } else {
                    [20, 200, 20]
                };
                rgb.extend_from_slice(&c);
            }
        }
        let m = segment(&rgb, w, h, 3, 4, 60.0);
        assert_eq!(m[15 * w + 12], 255);
        assert_eq!(m[15 * w + 20], 255, "the hole is filled");
        assert_eq!(m[2 * w + 2], 0);
        assert_eq!(m.iter().filter(|&&v| v == 255).count(), 20 * 14);
    }
}
