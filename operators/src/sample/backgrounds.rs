//! Random backgrounds for `sample.pairs`' background randomisation: what replaces the pixels
//! off the object's mask in a training image.
//!
//! Two styles. `noise` is smooth colour fractal noise at one random scale. `patterns` draws
//! each image from a family of procedural scenes — oriented stripes and plaids, rotated
//! checkerboards, flat-coloured Voronoi cells, colour gradients, fractal noise in a random
//! palette — and lays a second one over part of it through a noise mask, so that the
//! network sees many kinds of background around the same object and learns that none of
//! them is the object. None of the families is one of the renderer's built-in backgrounds
//! (`office`, `clutter`), so the tests on those stay backgrounds the network never saw.

use image::{GrayImage, Rgb, RgbImage};
use serde::{Deserialize, Serialize};

use crate::render::texture::{fbm, lerp, value_noise};
use crate::rng::Rng;

/// What a randomised background is made of.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackgroundStyle {
    /// Smooth colour fractal noise; its feature size is drawn per image from a range in
    /// pixels (`sample.pairs`' `noise_scale`, 4–16 px by default).
    #[default]
    Noise,
    /// A random procedural scene from several families (stripes, checkers, Voronoi cells,
    /// gradients, palette noise), two of them layered.
    Patterns,
}

/// What `sample.pairs`' `randomize_probability` decides on: the pair (both backgrounds
/// replaced or neither) or each image apart.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RandomizeScope {
    /// One draw per pair: both images' backgrounds are replaced, or neither.
    #[default]
    Pair,
    /// One draw per image: with a probability below 1 some pairs set a real background
    /// against a replaced one, as a test pair across two backgrounds does.
    Image,
}

/// Replaces the background (mask < 128) of `img` in the given style; `noise_scale` is the
/// range of the `noise` style's feature size in pixels (the other style ignores it).
pub fn randomize(img: &mut RgbImage, mask: &GrayImage, style: BackgroundStyle, noise_scale: [f32; 2], rng: &mut Rng) {
    match style {
        BackgroundStyle::Noise => noise(img, mask, noise_scale, rng),
        BackgroundStyle::Patterns => {
            let (w, h) = img.dimensions();
            let base = Pattern::draw(w, h, rng);
            let over = Pattern::draw(w, h, rng);
            // Where the second pattern covers the first: a smooth noise mask with a random
            // share and feature size.
            let (seed, scale, share) = (rng.next_u64(), 0.1 + 0.4 * rng.unit(), rng.unit() * 0.6);
            let dim = w.max(h) as f32;
            for (x, y, px) in img.enumerate_pixels_mut() {
                if mask.get_pixel(x, y).0[0] >= 128 {
                    continue;
                }
                let (u, v) = (x as f32 / dim, y as f32 / dim);
                let top = fbm(u / scale, v / scale, 3, seed) < share;
                *px = to_rgb(if top { over.at(u, v) } else { base.at(u, v) });
            }
        }
    }
}

/// Smooth random colour noise (the `noise` style) with a feature size drawn uniformly from
/// `[lo, hi]` pixels. Its levels are truncated, not rounded as [`to_rgb`] does: that is how
/// the style was first measured, and runs made before it moved into this module keep their
/// exact backgrounds (the default range 4–16 px draws the same sizes as it always did).
fn noise(img: &mut RgbImage, mask: &GrayImage, [lo, hi]: [f32; 2], rng: &mut Rng) {
    let seed = rng.next_u64();
    let scale = lo + (hi - lo) * rng.unit();
    for (x, y, px) in img.enumerate_pixels_mut() {
        if mask.get_pixel(x, y).0[0] < 128 {
            let (u, v) = (x as f32 / scale, y as f32 / scale);
            let c = |k: u64| (fbm(u, v, 3, seed.wrapping_add(k)) * 255.0) as u8;
            *px = Rgb([c(0), c(1), c(2)]);
        }
    }
}

/// One procedural pattern, in coordinates relative to the image's longer side (so a pattern
/// looks the same at every resolution).
enum Pattern {
    /// Bands of two colours across direction `dir`, `period` long; sharp or sinusoidal; a
    /// second set across them makes a plaid.
    Stripes { dir: [f32; 2], period: f32, sharp: bool, colors: [[f32; 3]; 2], cross: Option<([f32; 2], f32)> },
    /// A checkerboard of two colours rotated by the frame `dir`.
    Checker { dir: [f32; 2], cell: f32, colors: [[f32; 3]; 2] },
    /// Flat-coloured cells around random sites (nearest site wins).
    Cells { sites: Vec<([f32; 2], [f32; 3])> },
    /// A linear blend of two colours across direction `dir`, with faint grain.
    Gradient { dir: [f32; 2], colors: [[f32; 3]; 2], seed: u64 },
    /// Fractal noise mapped through a palette of three colours.
    Palette { scale: f32, octaves: u32, colors: [[f32; 3]; 3], seed: u64 },
}

impl Pattern {
    /// A random pattern for a `w`×`h` image.
    fn draw(w: u32, h: u32, rng: &mut Rng) -> Self {
        let mut color = || [rng.unit(), rng.unit(), rng.unit()];
        let colors2 = [color(), color()];
        let colors3 = [color(), color(), color()];
        let angle = rng.unit() * std::f32::consts::PI;
        let dir = [angle.cos(), angle.sin()];
        let seed = rng.next_u64();
        match rng.below(5) {
            0 => {
                let cross = (rng.unit() < 0.4).then(|| {
                    let a = angle + std::f32::consts::FRAC_PI_2 * (0.5 + rng.unit());
                    ([a.cos(), a.sin()], 0.01 + 0.1 * rng.unit())
                });
                Pattern::Stripes {
                    dir,
                    period: 0.01 + 0.12 * rng.unit(),
                    sharp: rng.unit() < 0.5,
                    colors: colors2,
                    cross,
                }
            }
            1 => Pattern::Checker { dir, cell: 0.01 + 0.08 * rng.unit(), colors: colors2 },
            2 => {
                let aspect = h as f32 / w.max(h) as f32;
                let across = w as f32 / w.max(h) as f32;
                let n = 8 + rng.below(120);
                let sites =
                    (0..n).map(|_| ([rng.unit() * across, rng.unit() * aspect], [rng.unit(), rng.unit(), rng.unit()]));
                Pattern::Cells { sites: sites.collect() }
            }
            3 => Pattern::Gradient { dir, colors: colors2, seed },
            _ => Pattern::Palette {
                scale: 0.005 + 0.2 * rng.unit(),
                octaves: 1 + rng.below(5) as u32,
                colors: colors3,
                seed,
            },
        }
    }

    /// The linear colour at (u, v).
    fn at(&self, u: f32, v: f32) -> [f32; 3] {
        match self {
            Pattern::Stripes { dir, period, sharp, colors, cross } => {
                let band = |d: &[f32; 2], p: f32| {
                    let t = (u * d[0] + v * d[1]) / p;
                    if *sharp {
                        f32::from(t.rem_euclid(1.0) < 0.5)
                    } else {
                        0.5 + 0.5 * (t * std::f32::consts::TAU).sin()
                    }
                };
                let mut t = band(dir, *period);
                if let Some((d, p)) = cross {
                    t = 0.5 * (t + band(d, *p));
                }
                lerp(colors[0], colors[1], t)
            }
            Pattern::Checker { dir, cell, colors } => {
                let (s, t) = ((u * dir[0] + v * dir[1]) / cell, (v * dir[0] - u * dir[1]) / cell);
                colors[((s.floor() + t.floor()) as i64).rem_euclid(2) as usize]
            }
            Pattern::Cells { sites } => {
                let d2 = |p: &[f32; 2]| (p[0] - u).powi(2) + (p[1] - v).powi(2);
                sites.iter().min_by(|a, b| d2(&a.0).total_cmp(&d2(&b.0))).map_or([0.5; 3], |s| s.1)
            }
            Pattern::Gradient { dir, colors, seed } => {
                let t = (u * dir[0] + v * dir[1]).clamp(0.0, 1.0);
                let grain = 0.08 * (value_noise(u * 200.0, v * 200.0, *seed) - 0.5);
                lerp(colors[0], colors[1], t).map(|c| c + grain)
            }
            Pattern::Palette { scale, octaves, colors, seed } => {
                let t = fbm(u / scale, v / scale, *octaves, *seed);
                if t < 0.5 {
                    lerp(colors[0], colors[1], 2.0 * t)
                } else {
                    lerp(colors[1], colors[2], 2.0 * t - 1.0)
                }
            }
        }
    }
}

/// A linear colour in [0, 1] (clamped) as 8-bit RGB, rounded to the nearest level.
fn to_rgb(c: [f32; 3]) -> Rgb<u8> {
    Rgb(c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn half_mask(w: u32, h: u32) -> GrayImage {
        GrayImage::from_fn(w, h, |x, _| image::Luma([if x < w / 2 { 255 } else { 0 }]))
    }

    #[test]
    fn only_the_background_changes_and_the_same_seed_gives_the_same_image() {
        let (w, h) = (48, 32);
        let orig = RgbImage::from_pixel(w, h, Rgb([1, 2, 3]));
        let mask = half_mask(w, h);
        for style in [BackgroundStyle::Noise, BackgroundStyle::Patterns] {
            let mut a = orig.clone();
            let mut b = orig.clone();
            randomize(&mut a, &mask, style, [4.0, 16.0], &mut Rng::new(5));
            randomize(&mut b, &mask, style, [4.0, 16.0], &mut Rng::new(5));
            assert_eq!(a, b, "{style:?}: seeded");
            for (x, y, p) in a.enumerate_pixels() {
                if x < w / 2 {
                    assert_eq!(p, orig.get_pixel(x, y), "{style:?}: object pixel ({x}, {y}) kept");
                }
            }
            let changed = a.enumerate_pixels().filter(|(x, y, p)| *x >= w / 2 && *p != orig.get_pixel(*x, *y)).count();
            assert!(changed > (w * h / 2) as usize * 9 / 10, "{style:?}: {changed} background pixels changed");
        }
    }

    #[test]
    fn patterns_vary_between_images() {
        // Over many draws the backgrounds differ in mean colour and in how much they vary
        // from pixel to pixel (flat cells and gradients against fine stripes and grain).
        let (w, h) = (64, 48);
        let mask = GrayImage::new(w, h);
        let mut rng = Rng::new(11);
        let mut means = Vec::new();
        let mut edges = Vec::new();
        for _ in 0..40 {
            let mut img = RgbImage::new(w, h);
            randomize(&mut img, &mask, BackgroundStyle::Patterns, [4.0, 16.0], &mut rng);
            let n = (w * h) as f32;
            means.push(img.pixels().map(|p| f32::from(p.0[0])).sum::<f32>() / n);
            let e = (1..w)
                .flat_map(|x| (0..h).map(move |y| (x, y)))
                .filter(|&(x, y)| img.get_pixel(x, y) != img.get_pixel(x - 1, y))
                .count();
            edges.push(e as f32 / n);
        }
        let spread =
            |v: &[f32]| v.iter().cloned().fold(f32::MIN, f32::max) - v.iter().cloned().fold(f32::MAX, f32::min);
        assert!(spread(&means) > 100.0, "mean red varies: {means:?}");
        assert!(spread(&edges) > 0.5, "from flat to busy: {edges:?}");
    }

    #[test]
    fn noise_features_grow_with_the_noise_scale() {
        // The mean colour step between horizontal neighbours falls as the features grow.
        let (w, h) = (96, 64);
        let mask = GrayImage::new(w, h);
        let roughness = |scale: [f32; 2]| {
            let mut img = RgbImage::new(w, h);
            randomize(&mut img, &mask, BackgroundStyle::Noise, scale, &mut Rng::new(3));
            let steps = (1..w).flat_map(|x| (0..h).map(move |y| (x, y))).map(|(x, y)| {
                let (p, q) = (img.get_pixel(x, y).0, img.get_pixel(x - 1, y).0);
                (0..3).map(|c| (i32::from(p[c]) - i32::from(q[c])).abs()).sum::<i32>()
            });
            steps.sum::<i32>() as f32 / ((w - 1) * h) as f32
        };
        let (fine, coarse) = (roughness([4.0, 4.0]), roughness([32.0, 32.0]));
        assert!(fine > 3.0 * coarse, "4 px noise steps {fine} per pixel, 32 px noise {coarse}");
    }
}
