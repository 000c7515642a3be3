//! Exact Euclidean distance transform (Felzenszwalb & Huttenlocher's lower envelope of
//! parabolas, one pass over the columns and one over the rows): for every pixel of an image,
//! the squared distance to the nearest pixel of a set.

/// Stands for "no pixel of the set on this line": far beyond any distance in an image, yet
/// finite, so that the envelope's intersections stay numbers.
const FAR: f64 = 1e20;

/// Squared distance transform of one line in place: `f[i]` becomes min over j of
/// `f[j] + (i − j)²`.
fn line(f: &mut [f64], v: &mut [usize], z: &mut [f64], out: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f64;
        let meet = |p: usize| (fq - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
        // z[0] is −∞: the loop stops at the first parabola at the latest.
        let mut s = meet(v[k]);
        while s <= z[k] {
            k -= 1;
            s = meet(v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    let mut k = 0usize;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *o = (q as f64 - p as f64).powi(2) + f[p];
    }
    f.copy_from_slice(out);
}

/// For every pixel of a `width` × `height` image (row-major), the squared Euclidean distance
/// to the nearest pixel where `set` is true (0 on the set); `None` everywhere when the set is
/// empty.
pub fn squared_distance_to(set: &[bool], width: usize, height: usize) -> Option<Vec<f64>> {
    assert_eq!(set.len(), width * height, "one flag per pixel");
    if !set.iter().any(|&s| s) {
        return None;
    }
    let mut d: Vec<f64> = set.iter().map(|&s| if s { 0.0 } else { FAR }).collect();
    let n = width.max(height);
    let (mut f, mut out, mut v, mut z) = (vec![0.0; n], vec![0.0; n], vec![0usize; n], vec![0.0; n + 1]);
    for x in 0..width {
        for y in 0..height {
            f[y] = d[y * width + x];
        }
        line(&mut f[..height], &mut v, &mut z, &mut out[..height]);
        for y in 0..height {
            d[y * width + x] = f[y];
        }
    }
    for row in d.chunks_mut(width) {
        line(row, &mut v, &mut z, &mut out[..width]);
    }
    Some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equals_brute_force_on_scattered_sets() {
        let (w, h) = (23usize, 17usize);
        let mut r = crate::rng::Rng::new(5);
        for density in [0.002, 0.03, 0.3] {
            let set: Vec<bool> = (0..w * h).map(|_| r.unit() < density).collect();
            let Some(d) = squared_distance_to(&set, w, h) else { continue };
            let points: Vec<(usize, usize)> = (0..w * h).filter(|&i| set[i]).map(|i| (i % w, i / w)).collect();
            for (i, &got) in d.iter().enumerate() {
                let (x, y) = (i % w, i / w);
                let brute = points
                    .iter()
                    .map(|&(px, py)| (x as f64 - px as f64).powi(2) + (y as f64 - py as f64).powi(2))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(got, brute, "pixel ({x}, {y}) at density {density}");
            }
        }
    }

    #[test]
    fn empty_set_has_no_distances() {
        assert_eq!(squared_distance_to(&[false; 6], 3, 2), None);
        assert_eq!(squared_distance_to(&[true, false, false], 3, 1), Some(vec![0.0, 1.0, 4.0]));
    }
}
