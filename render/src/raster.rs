//! The software rasterizer: a visibility pass (z-buffer of triangle ids and
//! perspective-correct barycentrics, parallel over bands of rows), then shading and the
//! exact ground-truth layers computed from it.

use image::{GrayImage, Luma, RgbImage};
use rayon::prelude::*;

use super::math::{dot, normalize, Camera, Pose, Vec3};
use super::mesh::Mesh;
use super::motion::Light;
use super::texture::sample_bilinear;
use descry_vision::{CoordMap, FlowField};

/// Marks a sample that sees no triangle.
pub const NO_TRIANGLE: u32 = u32::MAX;
const NEAR: f32 = 1e-3;
const BAND_ROWS: usize = 16;

/// Per-sample visibility: which triangle is nearest, where on it, and how deep.
#[derive(Clone, Debug)]
pub struct VisBuffer {
    /// Width of the sample grid.
    pub width: u32,
    /// Height of the sample grid.
    pub height: u32,
    /// Camera-space depth (z) per sample; infinity where empty.
    pub depth: Vec<f32>,
    /// Triangle index per sample, [`NO_TRIANGLE`] where empty.
    pub tri: Vec<u32>,
    /// Perspective-correct barycentrics (b1, b2) per sample; b0 = 1 − b1 − b2.
    pub bary: Vec<[f32; 2]>,
}

struct Setup {
    index: u32,
    s: [[f32; 2]; 3],
    inv_z: [f32; 3],
    inv_area: f32,
    bbox: [usize; 4],
}

fn edge(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Renders the visibility of `mesh` under `pose` on a grid of `sub`×`sub` samples per pixel.
pub fn visibility(mesh: &Mesh, pose: &Pose, camera: &Camera, sub: u32) -> VisBuffer {
    let (gw, gh) = ((camera.width * sub) as usize, (camera.height * sub) as usize);
    let cam_pts: Vec<Vec3> = mesh.positions.iter().map(|p| pose.apply(*p)).collect();
    let screen: Vec<[f32; 2]> = cam_pts
        .iter()
        .map(|p| {
            let [u, v] = camera.project(*p);
            [u * sub as f32, v * sub as f32]
        })
        .collect();
    let setups: Vec<Setup> = mesh
        .triangles
        .iter()
        .enumerate()
        .filter_map(|(i, t)| {
            let z = t.map(|k| cam_pts[k as usize][2]);
            if z.iter().any(|&z| z <= NEAR) {
                return None;
            }
            let s = t.map(|k| screen[k as usize]);
            let area = edge(s[0], s[1], s[2]);
            // With y pointing down, front faces (counter-clockwise in object space) have
            // negative screen area; closed meshes never show their back faces.
            if area.abs() < 1e-9 || (mesh.closed && area > 0.0) {
                return None;
            }
            let xs = s.map(|p| p[0]);
            let ys = s.map(|p| p[1]);
            let lo = |v: [f32; 3]| v.iter().copied().fold(f32::INFINITY, f32::min).floor().max(0.0);
            let hi = |v: [f32; 3], n: usize| {
                (v.iter().copied().fold(f32::NEG_INFINITY, f32::max).ceil().max(0.0) as usize).min(n)
            };
            let bbox = [lo(xs) as usize, lo(ys) as usize, hi(xs, gw), hi(ys, gh)];
            if bbox[0] >= bbox[2] || bbox[1] >= bbox[3] {
                return None;
            }
            Some(Setup { index: i as u32, s, inv_z: z.map(|z| 1.0 / z), inv_area: 1.0 / area, bbox })
        })
        .collect();

    // Bin triangles into bands once, so each band visits only the triangles it overlaps.
    let bands = gh.div_ceil(BAND_ROWS);
    let mut binned: Vec<Vec<u32>> = vec![Vec::new(); bands];
    for (k, t) in setups.iter().enumerate() {
        for bin in &mut binned[t.bbox[1] / BAND_ROWS..t.bbox[3].div_ceil(BAND_ROWS)] {
            bin.push(k as u32);
        }
    }
    let mut depth = vec![f32::INFINITY; gw * gh];
    let mut tri = vec![NO_TRIANGLE; gw * gh];
    let mut bary = vec![[0.0f32; 2]; gw * gh];
    let chunk = BAND_ROWS * gw;
    depth.par_chunks_mut(chunk).zip(tri.par_chunks_mut(chunk)).zip(bary.par_chunks_mut(chunk)).enumerate().for_each(
        |(band, ((depth, tri), bary))| {
            let y0 = band * BAND_ROWS;
            let y1 = (y0 + BAND_ROWS).min(gh);
            for &k in &binned[band] {
                let t = &setups[k as usize];
                // Edge functions are affine in x: step them instead of re-evaluating.
                let dw = [
                    -(t.s[2][1] - t.s[1][1]) * t.inv_area,
                    -(t.s[0][1] - t.s[2][1]) * t.inv_area,
                    -(t.s[1][1] - t.s[0][1]) * t.inv_area,
                ];
                for y in t.bbox[1].max(y0)..t.bbox[3].min(y1) {
                    let p = [t.bbox[0] as f32 + 0.5, y as f32 + 0.5];
                    let mut w = [
                        edge(t.s[1], t.s[2], p) * t.inv_area,
                        edge(t.s[2], t.s[0], p) * t.inv_area,
                        edge(t.s[0], t.s[1], p) * t.inv_area,
                    ];
                    let row = (y - y0) * gw;
                    for x in t.bbox[0]..t.bbox[2] {
                        if w[0] >= 0.0 && w[1] >= 0.0 && w[2] >= 0.0 {
                            let iz = w[0] * t.inv_z[0] + w[1] * t.inv_z[1] + w[2] * t.inv_z[2];
                            let z = 1.0 / iz;
                            let i = row + x;
                            if z < depth[i] {
                                depth[i] = z;
                                tri[i] = t.index;
                                bary[i] = [w[1] * t.inv_z[1] / iz, w[2] * t.inv_z[2] / iz];
                            }
                        }
                        w[0] += dw[0];
                        w[1] += dw[1];
                        w[2] += dw[2];
                    }
                }
            }
        },
    );
    VisBuffer { width: gw as u32, height: gh as u32, depth, tri, bary }
}

/// Interpolates a per-vertex attribute at sample `i` of `vis`.
fn interp<const N: usize>(
    mesh: &Mesh,
    vis: &VisBuffer,
    i: usize,
    attr: impl Fn(usize) -> [f32; N],
) -> Option<[f32; N]> {
    let t = vis.tri[i];
    if t == NO_TRIANGLE {
        return None;
    }
    let [b1, b2] = vis.bary[i];
    let b0 = 1.0 - b1 - b2;
    let [i0, i1, i2] = mesh.triangles[t as usize].map(|k| k as usize);
    let (a0, a1, a2) = (attr(i0), attr(i1), attr(i2));
    let mut out = [0.0; N];
    for k in 0..N {
        out[k] = b0 * a0[k] + b1 * a1[k] + b2 * a2[k];
    }
    Some(out)
}

/// Shading parameters of one frame.
pub struct Shading<'a> {
    /// The light.
    pub light: Light,
    /// Ambient share of the illumination (1 = no directional shading).
    pub ambient: f32,
    /// The background image (camera size).
    pub background: &'a RgbImage,
}

/// Shades a frame: Lambert + ambient over albedo × bilinear texture; each pixel averages
/// its `sub`×`sub` samples (anti-aliasing). Parallel over rows.
pub fn shade(mesh: &Mesh, pose: &Pose, vis: &VisBuffer, sub: u32, s: &Shading) -> RgbImage {
    let (w, h) = (vis.width / sub, vis.height / sub);
    let mut out = RgbImage::new(w, h);
    let gw = vis.width as usize;
    let samples = (sub * sub) as f32;
    out.par_chunks_mut(3 * w as usize).enumerate().for_each(|(y, row)| {
        for x in 0..w as usize {
            if sub == 1 && vis.tri[y * gw + x] == NO_TRIANGLE {
                row[3 * x..3 * x + 3].copy_from_slice(&s.background.get_pixel(x as u32, y as u32).0);
                continue;
            }
            let mut acc = [0.0f32; 3];
            for sy in 0..sub as usize {
                for sx in 0..sub as usize {
                    let i = (y * sub as usize + sy) * gw + x * sub as usize + sx;
                    let c = match interp(mesh, vis, i, |k| {
                        let [u, v] = mesh.uvs[k];
                        let n = mesh.normals[k];
                        [u, v, n[0], n[1], n[2]]
                    }) {
                        None => {
                            let p = s.background.get_pixel(x as u32, y as u32).0;
                            [p[0] as f32 / 255.0, p[1] as f32 / 255.0, p[2] as f32 / 255.0]
                        }
                        Some([u, v, nx, ny, nz]) => {
                            let m = &mesh.materials[mesh.tri_material[vis.tri[i] as usize] as usize];
                            let tex = m.texture.as_ref().map(|t| sample_bilinear(t, u, v)).unwrap_or([1.0; 3]);
                            let n = normalize(pose.r.apply([nx, ny, nz]));
                            let lambert = dot(n, s.light.direction).max(0.0) * s.light.intensity;
                            let k = s.ambient + (1.0 - s.ambient) * lambert;
                            [m.albedo[0] * tex[0] * k, m.albedo[1] * tex[1] * k, m.albedo[2] * tex[2] * k]
                        }
                    };
                    for (a, c) in acc.iter_mut().zip(c) {
                        *a += c;
                    }
                }
            }
            let px = acc.map(|a| ((a / samples).clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
            row[3 * x..3 * x + 3].copy_from_slice(&px);
        }
    });
    out
}

/// Object mask and object-coordinate map from a one-sample-per-pixel visibility buffer.
pub fn mask_and_coords(mesh: &Mesh, vis: &VisBuffer) -> (GrayImage, CoordMap) {
    let (w, h) = (vis.width, vis.height);
    let mut data = vec![f32::NAN; w as usize * h as usize * 3];
    data.par_chunks_mut(3 * w as usize).enumerate().for_each(|(y, row)| {
        for x in 0..w as usize {
            if let Some(p) = interp(mesh, vis, y * w as usize + x, |k| mesh.positions[k]) {
                row[3 * x..3 * x + 3].copy_from_slice(&p);
            }
        }
    });
    let mask =
        GrayImage::from_fn(w, h, |x, y| Luma([if vis.tri[(y * w + x) as usize] != NO_TRIANGLE { 255 } else { 0 }]));
    (mask, CoordMap { width: w, height: h, data })
}

/// Exact forward flow from a frame to the next and its validity: an object pixel moves
/// where its surface point projects under the next pose, and is valid when that point is
/// in view and not hidden (its depth matches the next frame's z-buffer). Background is
/// static: flow 0, valid unless the object covers it in the next frame.
pub fn flow_to_next(
    coords: &CoordMap,
    next_pose: &Pose,
    next_vis: &VisBuffer,
    camera: &Camera,
) -> (FlowField, GrayImage) {
    let (w, h) = (coords.width, coords.height);
    let mut flow = FlowField::zeros(w, h);
    let mut valid = GrayImage::new(w, h);
    let depth_at = |x: i64, y: i64| {
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            f32::INFINITY
        } else {
            next_vis.depth[(y as u32 * w + x as u32) as usize]
        }
    };
    flow.data.par_chunks_mut(2 * w as usize).zip(valid.par_chunks_mut(w as usize)).enumerate().for_each(
        |(y, (frow, vrow))| {
            for x in 0..w as usize {
                let i = y * w as usize + x;
                match coords.get(x as u32, y as u32) {
                    None => {
                        vrow[x] = if next_vis.tri[i] == NO_TRIANGLE { 255 } else { 0 };
                    }
                    Some(p) => {
                        let q = next_pose.apply(p);
                        let [u, v] = camera.project(q);
                        frow[2 * x] = u - (x as f32 + 0.5);
                        frow[2 * x + 1] = v - (y as f32 + 0.5);
                        let inside = q[2] > NEAR && u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32;
                        let tol = 0.004 * q[2];
                        let (cx, cy) = (u.floor() as i64, v.floor() as i64);
                        let seen = inside
                            && (-1..=1).any(|dy| (-1..=1).any(|dx| (depth_at(cx + dx, cy + dy) - q[2]).abs() <= tol));
                        vrow[x] = if seen { 255 } else { 0 };
                    }
                }
            }
        },
    );
    (flow, valid)
}
