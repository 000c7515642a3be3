//! Scale augmentation of a pair's B: a zoom by a random factor about B's object centroid,
//! applied to its image and mask, with match targets mapped alike.

use image::{GrayImage, Luma, Rgb, RgbImage};

use crate::rng::Rng;

/// A zoom by `factor` about `centre` (continuous pixel coordinates: pixel (x, y) covers
/// [x, x + 1) × [y, y + 1)); what comes from outside the frame is black.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Zoom {
    /// Scale: above 1 enlarges B's content, below 1 shrinks it.
    pub factor: f32,
    /// Fixed point of the zoom.
    pub centre: [f32; 2],
}

impl Zoom {
    /// With `strength` s > 0, a factor drawn log-uniformly in [1 / (1 + s), 1 + s] about the
    /// centroid of `mask`'s set pixels (the frame's centre without any); `None`, drawing
    /// nothing, for s = 0.
    pub fn draw(strength: f32, mask: &GrayImage, rng: &mut Rng) -> Option<Self> {
        if strength <= 0.0 {
            return None;
        }
        let span = (1.0 + strength).ln();
        let factor = ((2.0 * rng.unit() - 1.0) * span).exp();
        let (mut n, mut sx, mut sy) = (0u64, 0f64, 0f64);
        for (x, y, v) in mask.enumerate_pixels() {
            if v.0[0] > 127 {
                n += 1;
                sx += f64::from(x) + 0.5;
                sy += f64::from(y) + 0.5;
            }
        }
        let centre = if n == 0 {
            [mask.width() as f32 / 2.0, mask.height() as f32 / 2.0]
        } else {
            [(sx / n as f64) as f32, (sy / n as f64) as f32]
        };
        Some(Zoom { factor, centre })
    }

    /// Where the point (u, v) of the original lands in the zoomed image.
    pub fn map(&self, u: f32, v: f32) -> (f32, f32) {
        let [cx, cy] = self.centre;
        (cx + self.factor * (u - cx), cy + self.factor * (v - cy))
    }

    /// The point of the original that the zoomed image shows at (u, v).
    fn source(&self, u: f32, v: f32) -> (f32, f32) {
        let [cx, cy] = self.centre;
        (cx + (u - cx) / self.factor, cy + (v - cy) / self.factor)
    }

    /// The zoomed image, bilinearly interpolated.
    pub fn image(&self, img: &RgbImage) -> RgbImage {
        let (w, h) = img.dimensions();
        RgbImage::from_fn(w, h, |x, y| {
            let (u, v) = self.source(x as f32 + 0.5, y as f32 + 0.5);
            bilinear(img, u - 0.5, v - 0.5)
        })
    }

    /// The zoomed mask, by nearest neighbour (unset outside the frame).
    pub fn mask(&self, mask: &GrayImage) -> GrayImage {
        let (w, h) = mask.dimensions();
        GrayImage::from_fn(w, h, |x, y| {
            let (u, v) = self.source(x as f32 + 0.5, y as f32 + 0.5);
            if u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32 {
                *mask.get_pixel(u as u32, v as u32)
            } else {
                Luma([0])
            }
        })
    }
}

/// `img` at the continuous position (x, y) of pixel centres; black outside the frame.
fn bilinear(img: &RgbImage, x: f32, y: f32) -> Rgb<u8> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (x0, y0) = (x.floor() as i64, y.floor() as i64);
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let at = |xi: i64, yi: i64| -> [f32; 3] {
        if xi < 0 || yi < 0 || xi >= w || yi >= h {
            [0.0; 3]
        } else {
            img.get_pixel(xi as u32, yi as u32).0.map(f32::from)
        }
    };
    let (p00, p10, p01, p11) = (at(x0, y0), at(x0 + 1, y0), at(x0, y0 + 1), at(x0 + 1, y0 + 1));
    Rgb(std::array::from_fn(|k| {
        let top = p00[k] * (1.0 - fx) + p10[k] * fx;
        let bottom = p01[k] * (1.0 - fx) + p11[k] * fx;
        (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_strength_draws_nothing_and_factors_stay_in_range() {
        let mask = GrayImage::from_fn(8, 6, |x, y| Luma([if x >= 4 && y >= 2 { 255 } else { 0 }]));
        let mut rng = Rng::new(3);
        let before = rng.clone().unit();
        assert_eq!(Zoom::draw(0.0, &mask, &mut rng), None);
        assert_eq!(rng.unit(), before, "strength 0 leaves the random stream alone");
        for seed in 0..50 {
            let z = Zoom::draw(0.5, &mask, &mut Rng::new(seed)).unwrap();
            assert!((1.0 / 1.5 - 1e-6..=1.5 + 1e-6).contains(&z.factor), "{z:?}");
            assert_eq!(z.centre, [6.0, 4.0], "the centroid of the set pixels");
        }
    }

    #[test]
    fn the_zoomed_image_shows_each_point_where_map_puts_it() {
        // A single bright pixel (5, 4), centre (5.5, 4.5): zoomed by 2 about (4, 3) its centre
        // lands at (4 + 2 · 1.5, 3 + 2 · 1.5) = (7, 6).
        let mut img = RgbImage::new(12, 10);
        img.put_pixel(5, 4, Rgb([200, 100, 50]));
        let z = Zoom { factor: 2.0, centre: [4.0, 3.0] };
        assert_eq!(z.map(5.5, 4.5), (7.0, 6.0));
        let out = z.image(&img);
        // The pixel is 2×2 after the zoom, centred on (7, 6): pixels 6 and 7 in each direction.
        assert!(out.get_pixel(6, 5).0[0] > 40 && out.get_pixel(7, 6).0[0] > 40, "{:?}", out.get_pixel(6, 5));
        assert_eq!(out.get_pixel(0, 0).0, [0, 0, 0]);
        let mut mask = GrayImage::new(12, 10);
        mask.put_pixel(5, 4, Luma([255]));
        let zm = z.mask(&mask);
        let set: Vec<(u32, u32)> = zm.enumerate_pixels().filter(|p| p.2 .0[0] > 0).map(|p| (p.0, p.1)).collect();
        assert_eq!(set, vec![(6, 5), (7, 5), (6, 6), (7, 6)]);
        // Shrinking leaves black borders: the corner comes from outside the frame.
        let small = Zoom { factor: 0.5, centre: [6.0, 5.0] }.image(&RgbImage::from_pixel(12, 10, Rgb([90, 90, 90])));
        assert_eq!((small.get_pixel(0, 0).0, small.get_pixel(6, 5).0), ([0, 0, 0], [90, 90, 90]));
    }
}
