//! Ground-truth correspondence between any two frames from their object-coordinate maps:
//! the pixel of B whose surface point is nearest to that of a query pixel of A, if within
//! a tolerance (else the point is not visible in B). A uniform 3-D grid over B's surface
//! points makes each query a look-up in 27 cells. `flow` gives pseudo ground truth from a
//! checked optical flow where no coordinate maps exist.

pub mod flow;
pub mod matches;

use std::collections::HashMap;

use crate::types::CoordMap;

/// A spatial index over the surface points seen in one frame.
pub struct SurfaceIndex<'a> {
    map: &'a CoordMap,
    cell: f32,
    cells: HashMap<(i32, i32, i32), Vec<u32>>,
}

impl<'a> SurfaceIndex<'a> {
    /// Indexes every non-NaN pixel of `map` in cells of side `cell` (use the match tolerance).
    pub fn new(map: &'a CoordMap, cell: f32) -> Self {
        let cell = cell.max(1e-6);
        let mut cells: HashMap<(i32, i32, i32), Vec<u32>> = HashMap::new();
        for i in 0..(map.width * map.height) as usize {
            let p = [map.data[3 * i], map.data[3 * i + 1], map.data[3 * i + 2]];
            if !p[0].is_nan() {
                cells.entry(key(p, cell)).or_default().push(i as u32);
            }
        }
        SurfaceIndex { map, cell, cells }
    }

    /// The pixel whose surface point is nearest to `p`, if closer than `tolerance`
    /// (at most the cell size). Ties go to the lowest pixel index, so results are stable.
    pub fn nearest(&self, p: [f32; 3], tolerance: f32) -> Option<[u32; 2]> {
        let (cx, cy, cz) = key(p, self.cell);
        let mut best: Option<(f32, u32)> = None;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(list) = self.cells.get(&(cx + dx, cy + dy, cz + dz)) else { continue };
                    for &i in list {
                        let q = &self.map.data[3 * i as usize..3 * i as usize + 3];
                        let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
                        if best.is_none_or(|(bd, bi)| d < bd || (d == bd && i < bi)) {
                            best = Some((d, i));
                        }
                    }
                }
            }
        }
        best.filter(|(d, _)| d.sqrt() <= tolerance).map(|(_, i)| [i % self.map.width, i / self.map.width])
    }
}

fn key(p: [f32; 3], cell: f32) -> (i32, i32, i32) {
    ((p[0] / cell).floor() as i32, (p[1] / cell).floor() as i32, (p[2] / cell).floor() as i32)
}

/// The object-space distance between the surface points of neighbouring pixels at (x, y)
/// of `map`: the size of one pixel on the surface there (the smallest over the four
/// neighbours, so that a depth edge beside the pixel does not inflate it).
pub fn footprint(map: &CoordMap, x: u32, y: u32) -> Option<f32> {
    let p = map.get(x, y)?;
    let mut best: Option<f32> = None;
    for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
        if nx < 0 || ny < 0 || nx >= map.width as i64 || ny >= map.height as i64 {
            continue;
        }
        if let Some(q) = map.get(nx as u32, ny as u32) {
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            best = Some(best.map_or(d, |b: f32| b.min(d)));
        }
    }
    best
}

/// For each query pixel of A: its ground-truth match in B, or `None` when the query is off
/// the object or its surface point is not visible in B — no point seen in B lies within
/// `tolerance_px` pixel footprints (measured around the query in A) of it.
pub fn correspondences(a: &CoordMap, b: &CoordMap, queries: &[[u32; 2]], tolerance_px: f32) -> Vec<Option<[u32; 2]>> {
    let tolerances: Vec<Option<f32>> =
        queries.iter().map(|&[x, y]| footprint(a, x, y).map(|f| (f * tolerance_px).max(1e-6))).collect();
    let cell = tolerances.iter().flatten().copied().fold(0.0f32, f32::max);
    if cell == 0.0 {
        return vec![None; queries.len()];
    }
    let index = SurfaceIndex::new(b, cell);
    queries
        .iter()
        .zip(tolerances)
        .map(|(&[x, y], tol)| a.get(x, y).zip(tol).and_then(|(p, tol)| index.nearest(p, tol)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(w: u32, h: u32, f: impl Fn(u32, u32) -> Option<[f32; 3]>) -> CoordMap {
        let mut data = vec![f32::NAN; (w * h * 3) as usize];
        for y in 0..h {
            for x in 0..w {
                if let Some(p) = f(x, y) {
                    let i = 3 * (y * w + x) as usize;
                    data[i..i + 3].copy_from_slice(&p);
                }
            }
        }
        CoordMap { width: w, height: h, data }
    }

    #[test]
    fn finds_shifted_points_and_rejects_unseen_ones() {
        // B shows the same surface shifted by (3, 1) pixels, and not its left part.
        let a = map(20, 10, |x, y| Some([x as f32 * 0.01, y as f32 * 0.01, 0.0]));
        let b = map(20, 10, |x, y| (x >= 8).then_some([(x as f32 - 3.0) * 0.01, (y as f32 - 1.0) * 0.01, 0.0]));
        let m = correspondences(&a, &b, &[[10, 4], [2, 4], [16, 8]], 0.4);
        assert!((footprint(&a, 3, 3).unwrap() - 0.01).abs() < 1e-6);
        assert_eq!(m, vec![Some([13, 5]), None, Some([19, 9])]);
    }
}
