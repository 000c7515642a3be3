//! Drawing for `eval.track`: the patch's points, their colours and side-by-side tiles.

use image::{Rgb, RgbImage};

/// A filled disc of radius `r` at `p`, clipped to the image.
pub fn dot(img: &mut RgbImage, p: [u32; 2], r: i32, c: Rgb<u8>) {
    let (w, h) = (img.width() as i32, img.height() as i32);
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (p[0] as i32 + dx, p[1] as i32 + dy);
            if dx * dx + dy * dy <= r * r && x >= 0 && y >= 0 && x < w && y < h {
                img.put_pixel(x as u32, y as u32, c);
            }
        }
    }
}

/// Colour of patch point (i, j) of an n×n patch: a 2-D colour ramp, so neighbours look alike.
pub fn colour(i: u32, j: u32, n: u32) -> Rgb<u8> {
    let s = |v: u32| if n <= 1 { 128 } else { (40 + 215 * v / (n - 1)) as u8 };
    Rgb([s(i), s(j), 255 - s(i) / 2])
}

/// `a` and `b` next to each other, 4 white pixels apart.
pub fn side_by_side(a: &RgbImage, b: &RgbImage) -> RgbImage {
    let gap = 4;
    let mut out = RgbImage::from_pixel(a.width() + gap + b.width(), a.height().max(b.height()), Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, a, 0, 0);
    image::imageops::overlay(&mut out, b, (a.width() + gap).into(), 0);
    out
}

/// The `patch × patch` points `spacing` apart around `centre` that fall inside the frame,
/// each with its colour.
pub fn patch_points(centre: [u32; 2], patch: u32, spacing: u32, (w, h): (u32, u32)) -> Vec<([u32; 2], Rgb<u8>)> {
    let half = (patch as i64 - 1) / 2;
    let mut points: Vec<([u32; 2], Rgb<u8>)> = Vec::new();
    for j in 0..patch {
        for i in 0..patch {
            let x = centre[0] as i64 + (i64::from(i) - half) * i64::from(spacing);
            let y = centre[1] as i64 + (i64::from(j) - half) * i64::from(spacing);
            if x >= 0 && y >= 0 && x < w as i64 && y < h as i64 {
                points.push(([x as u32, y as u32], colour(i, j, patch)));
            }
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dots_colours_and_patches() {
        assert_ne!(colour(0, 0, 5), colour(4, 4, 5));
        let mut img = RgbImage::new(5, 5);
        dot(&mut img, [0, 0], 1, Rgb([9, 9, 9]));
        assert_eq!(img.get_pixel(1, 0).0, [9, 9, 9]);
        assert_eq!(img.get_pixel(1, 1).0, [0, 0, 0], "radius 1 is a plus shape");
        let pts = patch_points([0, 0], 3, 2, (10, 10));
        assert_eq!(pts.iter().map(|p| p.0).collect::<Vec<_>>(), vec![[0, 0], [2, 0], [0, 2], [2, 2]]);
        assert_eq!(side_by_side(&img, &img).dimensions(), (14, 5));
    }
}
