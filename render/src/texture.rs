//! Procedural textures and backgrounds (no assets needed), and bilinear texture sampling.

use image::{Rgb, RgbImage};

use descry_graph::seed::mix;

/// Smooth value noise in [0, 1] at (x, y), lattice spacing 1, seeded.
pub fn value_noise(x: f32, y: f32, seed: u64) -> f32 {
    let (xi, yi) = (x.floor(), y.floor());
    let (fx, fy) = (x - xi, y - yi);
    let h = |i: f32, j: f32| {
        let k =
            mix(seed ^ mix((i as i64 as u64).wrapping_mul(0x9E37_79B9) ^ (j as i64 as u64).wrapping_mul(0x85EB_CA6B)));
        (k >> 40) as f32 / (1u64 << 24) as f32
    };
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let top = h(xi, yi) * (1.0 - sx) + h(xi + 1.0, yi) * sx;
    let bottom = h(xi, yi + 1.0) * (1.0 - sx) + h(xi + 1.0, yi + 1.0) * sx;
    top * (1.0 - sy) + bottom * sy
}

/// Fractal noise: `octaves` of value noise, each at double frequency and half amplitude.
pub fn fbm(x: f32, y: f32, octaves: u32, seed: u64) -> f32 {
    let (mut sum, mut amp, mut freq, mut total) = (0.0, 1.0, 1.0, 0.0);
    for o in 0..octaves {
        sum += amp * value_noise(x * freq, y * freq, seed.wrapping_add(u64::from(o)));
        total += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / total
}

/// Linear blend of two colours: `a` at t = 0, `b` at t = 1.
pub fn lerp(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

fn to_rgb(c: [f32; 3]) -> Rgb<u8> {
    Rgb([
        (c[0].clamp(0.0, 1.0) * 255.0) as u8,
        (c[1].clamp(0.0, 1.0) * 255.0) as u8,
        (c[2].clamp(0.0, 1.0) * 255.0) as u8,
    ])
}

/// A richly textured skin for figure-like objects: camouflage-like patches in greens and
/// browns, veins, spots and fine grain — plenty of local structure everywhere.
pub fn rich_texture(size: u32, seed: u64) -> RgbImage {
    let palette = [[0.20, 0.45, 0.15], [0.35, 0.60, 0.20], [0.45, 0.35, 0.20], [0.75, 0.70, 0.35], [0.10, 0.25, 0.12]];
    let s = size as f32;
    RgbImage::from_fn(size, size, |x, y| {
        let (u, v) = (x as f32 / s * 8.0, y as f32 / s * 8.0);
        let patch = fbm(u, v, 3, seed);
        let idx = ((patch * 1.6 - 0.3).clamp(0.0, 0.999) * palette.len() as f32) as usize;
        let mut c = palette[idx];
        let vein = (fbm(u * 2.0, v * 2.0, 4, seed + 11) * 12.0).sin().abs();
        if vein < 0.08 {
            c = lerp(c, [0.05, 0.08, 0.05], 0.7);
        }
        let spot = value_noise(u * 6.0, v * 6.0, seed + 23);
        if spot > 0.86 {
            c = lerp(c, [0.85, 0.2, 0.15], 0.8);
        }
        let grain = value_noise(u * 40.0, v * 40.0, seed + 37) - 0.5;
        to_rgb([c[0] + 0.12 * grain, c[1] + 0.12 * grain, c[2] + 0.12 * grain])
    })
}

/// The built-in backgrounds.
pub const BACKGROUNDS: &[&str] = &["office", "clutter", "plain"];

/// A procedural background by name (see [`BACKGROUNDS`]), or `None` for an unknown name.
pub fn background(name: &str, width: u32, height: u32, seed: u64) -> Option<RgbImage> {
    match name {
        "office" => Some(office(width, height, seed)),
        "clutter" => Some(clutter(width, height, seed)),
        "plain" => Some(RgbImage::from_pixel(width, height, Rgb([128, 128, 128]))),
        _ => None,
    }
}

/// A room: a painted wall with a window and a bookshelf, above a wooden floor.
fn office(w: u32, h: u32, seed: u64) -> RgbImage {
    let (wf, hf) = (w as f32, h as f32);
    let horizon = 0.68 * hf;
    let books: Vec<(f32, [f32; 3])> = (0..24)
        .map(|i| {
            let k = mix(seed ^ (i as u64 + 1));
            let c = [(k & 255) as f32 / 255.0, ((k >> 8) & 255) as f32 / 255.0, ((k >> 16) & 255) as f32 / 255.0];
            (0.6 + 0.4 * ((k >> 24) & 255) as f32 / 255.0, lerp(c, [0.4, 0.3, 0.25], 0.4))
        })
        .collect();
    RgbImage::from_fn(w, h, |x, y| {
        let (xf, yf) = (x as f32, y as f32);
        let (u, v) = (xf / wf, yf / hf);
        let c = if yf > horizon {
            let plank = ((v - 0.68) * 40.0).floor();
            let wood = fbm(u * 3.0, plank * 3.7 + u * 40.0, 3, seed + 5);
            lerp([0.45, 0.30, 0.18], [0.62, 0.44, 0.26], wood)
        } else if (0.08..0.38).contains(&u) && (0.10..0.45).contains(&v) {
            let frame = (u - 0.23).abs() < 0.006 || (v - 0.275).abs() < 0.008;
            if frame {
                [0.9, 0.9, 0.88]
            } else {
                lerp([0.55, 0.75, 0.95], [0.8, 0.9, 1.0], 1.0 - v * 2.0)
            }
        } else if (0.55..0.92).contains(&u) && (0.15..0.62).contains(&v) {
            let shelf = ((v - 0.15) / 0.47 * 3.0).fract();
            if shelf > 0.92 {
                [0.35, 0.22, 0.12]
            } else {
                let slot = (((u - 0.55) / 0.37) * books.len() as f32) as usize % books.len();
                let (height, col) = books[slot];
                if shelf > 0.92 - 0.9 * height {
                    col
                } else {
                    [0.30, 0.20, 0.12]
                }
            }
        } else {
            let n = fbm(u * 6.0, v * 6.0, 4, seed + 9);
            lerp([0.78, 0.74, 0.64], [0.88, 0.85, 0.76], n)
        };
        to_rgb(c)
    })
}

/// A busy scene: coloured fractal noise with many overlapping discs and bars.
fn clutter(w: u32, h: u32, seed: u64) -> RgbImage {
    let shapes: Vec<([f32; 4], [f32; 3])> = (0..40)
        .map(|i| {
            let k = mix(seed.wrapping_mul(31) ^ (i as u64 + 7));
            let f = |s: u32| ((k >> s) & 1023) as f32 / 1023.0;
            ([f(0), f(10), 0.03 + 0.12 * f(20), f(30)], [f(40), f(50), f(5)])
        })
        .collect();
    RgbImage::from_fn(w, h, |x, y| {
        let (u, v) = (x as f32 / w as f32, y as f32 / h as f32 * h as f32 / w as f32);
        let mut c =
            [fbm(u * 5.0, v * 5.0, 5, seed), fbm(u * 5.0, v * 5.0, 5, seed + 1), fbm(u * 5.0, v * 5.0, 5, seed + 2)];
        for (s, col) in &shapes {
            let (sx, sy, r, kind) = (s[0], s[1] * h as f32 / w as f32, s[2], s[3]);
            let inside = if kind < 0.5 {
                (u - sx).powi(2) + (v - sy).powi(2) < r * r
            } else {
                (u - sx).abs() < r * 1.5 && (v - sy).abs() < r * 0.3
            };
            if inside {
                c = *col;
            }
        }
        to_rgb(c)
    })
}

/// Bilinear sample of `tex` at texture coordinates (u, v) with wrap-around; v = 0 is the
/// bottom row (OBJ convention). Returns linear RGB in [0, 1].
pub fn sample_bilinear(tex: &RgbImage, u: f32, v: f32) -> [f32; 3] {
    let (w, h) = (tex.width() as usize, tex.height() as usize);
    let x = (u - u.floor()) * w as f32 - 0.5;
    let y = (1.0 - (v - v.floor())) * h as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let wrap = |a: f32, n: usize| (a as i64).rem_euclid(n as i64) as usize;
    let (xa, xb, ya, yb) = (wrap(x0, w), wrap(x0 + 1.0, w), wrap(y0, h), wrap(y0 + 1.0, h));
    let raw = tex.as_raw();
    let px = |xx: usize, yy: usize| {
        let i = 3 * (yy * w + xx);
        [f32::from(raw[i]), f32::from(raw[i + 1]), f32::from(raw[i + 2])]
    };
    let top = lerp(px(xa, ya), px(xb, ya), fx);
    let bottom = lerp(px(xa, yb), px(xb, yb), fx);
    lerp(top, bottom, fy).map(|c| c / 255.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_deterministic_and_in_range() {
        for i in 0..100 {
            let n = fbm(i as f32 * 0.37, i as f32 * 0.11, 4, 3);
            assert!((0.0..=1.0).contains(&n));
            assert_eq!(n, fbm(i as f32 * 0.37, i as f32 * 0.11, 4, 3));
        }
    }

    #[test]
    fn backgrounds_differ() {
        let a = background("office", 64, 48, 1).unwrap();
        let b = background("clutter", 64, 48, 1).unwrap();
        let diff: u64 = a.pixels().zip(b.pixels()).map(|(p, q)| (p.0[0] as i64 - q.0[0] as i64).unsigned_abs()).sum();
        assert!(diff > 64 * 48 * 20);
        assert!(background("nope", 4, 4, 1).is_none());
    }

    #[test]
    fn bilinear_sampling_hits_texel_centres() {
        let tex = RgbImage::from_fn(2, 2, |x, y| Rgb([x as u8 * 255, y as u8 * 255, 0]));
        let c = sample_bilinear(&tex, 0.75, 0.75);
        assert!((c[0] - 1.0).abs() < 1e-6 && c[1].abs() < 1e-6, "{c:?}");
    }
}
