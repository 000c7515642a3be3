//! Photometric augmentation for `sample.pairs`: a random change of brightness, contrast and
//! saturation of a whole training image, drawn for A and B apart, so that the network sees
//! the same surface point under more lighting than the training video has and learns
//! descriptors that do not follow the light.
//!
//! Only the pixels change, never their positions: matches and non-matches stay where the
//! flow put them.

use image::RgbImage;

use crate::rng::Rng;

/// The three factors of one image's change, each in [1 − s, 1 + s] for a strength s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jitter {
    /// Multiplies every channel (the light's intensity).
    pub brightness: f32,
    /// Scales the distance of each channel from the image's mean grey.
    pub contrast: f32,
    /// Scales the distance of each channel from the pixel's own grey (0 would be greyscale).
    pub saturation: f32,
}

impl Jitter {
    /// Draws the factors for strength `s` (0 ≤ s < 1): each uniform in [1 − s, 1 + s].
    pub fn draw(s: f32, rng: &mut Rng) -> Self {
        let mut factor = || 1.0 + s * (2.0 * rng.unit() - 1.0);
        Jitter { brightness: factor(), contrast: factor(), saturation: factor() }
    }

    /// Applies the change to `img` in place: saturation about each pixel's grey, then
    /// contrast about the image's mean grey, then brightness; values clamped to 0–255.
    pub fn apply(&self, img: &mut RgbImage) {
        let n = u64::from(img.width()) * u64::from(img.height());
        if n == 0 {
            return;
        }
        // Integer sum: the mean does not depend on summation order (or threads).
        let sum: u64 = img.pixels().map(|p| u64::from(grey_x1000(p.0))).sum();
        let mean = sum as f32 / (1000.0 * n as f32);
        for px in img.pixels_mut() {
            let grey = grey_x1000(px.0) as f32 / 1000.0;
            for c in px.0.iter_mut() {
                let v = grey + self.saturation * (f32::from(*c) - grey);
                let v = mean + self.contrast * (v - mean);
                *c = (self.brightness * v).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// Rec. 601 luma of a pixel, times 1000 (exact in integers).
fn grey_x1000([r, g, b]: [u8; 3]) -> u32 {
    299 * u32::from(r) + 587 * u32::from(g) + 114 * u32::from(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn picture() -> RgbImage {
        RgbImage::from_fn(16, 12, |x, y| image::Rgb([(x * 15) as u8, (y * 20) as u8, 90]))
    }

    #[test]
    fn unit_factors_change_nothing() {
        let mut img = picture();
        Jitter { brightness: 1.0, contrast: 1.0, saturation: 1.0 }.apply(&mut img);
        assert_eq!(img, picture());
    }

    #[test]
    fn each_factor_does_what_it_says() {
        let (r, g, b) = (200u8, 100u8, 50u8);
        let one = |j: Jitter| {
            let mut img = RgbImage::from_pixel(2, 1, image::Rgb([r, g, b]));
            img.put_pixel(1, 0, image::Rgb([0, 0, 0]));
            j.apply(&mut img);
            img.get_pixel(0, 0).0
        };
        let unit = Jitter { brightness: 1.0, contrast: 1.0, saturation: 1.0 };
        // Brightness: every channel times the factor.
        assert_eq!(one(Jitter { brightness: 1.2, ..unit }), [240, 120, 60]);
        // Saturation 0: the pixel's grey (0.299·200 + 0.587·100 + 0.114·50 = 124.2).
        assert_eq!(one(Jitter { saturation: 0.0, ..unit }), [124, 124, 124]);
        // Contrast 0: the image's mean grey, (124.2 + 0) / 2.
        assert_eq!(one(Jitter { contrast: 0.0, ..unit }), [62, 62, 62]);
        // Values clamp instead of wrapping.
        assert_eq!(one(Jitter { brightness: 2.0, ..unit }), [255, 200, 100]);
    }

    #[test]
    fn factors_lie_in_range_and_follow_the_seed() {
        let mut rng = Rng::new(9);
        for _ in 0..200 {
            let j = Jitter::draw(0.3, &mut rng);
            for f in [j.brightness, j.contrast, j.saturation] {
                assert!((0.7..=1.3).contains(&f), "{j:?}");
            }
        }
        assert_eq!(Jitter::draw(0.3, &mut Rng::new(4)), Jitter::draw(0.3, &mut Rng::new(4)));
        assert_ne!(Jitter::draw(0.3, &mut Rng::new(4)), Jitter::draw(0.3, &mut Rng::new(5)));
    }
}
