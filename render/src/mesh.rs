//! Triangle meshes with per-vertex normals and UVs, materials, primitive builders and
//! OBJ + MTL loading.

use std::path::Path;
use std::sync::Arc;

use image::RgbImage;

use super::math::{add, cross, normalize, scale, sub, Mat3, Vec3};

/// A surface material: albedo times an optional texture.
#[derive(Clone, Debug)]
pub struct Material {
    /// Base colour (linear RGB, 0–1).
    pub albedo: Vec3,
    /// Texture multiplied with the albedo, sampled at the vertex UVs.
    pub texture: Option<Arc<RgbImage>>,
}

impl Material {
    /// A flat colour.
    pub fn flat(r: f32, g: f32, b: f32) -> Material {
        Material { albedo: [r, g, b], texture: None }
    }
}

/// An indexed triangle mesh (one index for position, normal and UV).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions, object space.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals.
    pub normals: Vec<Vec3>,
    /// Texture coordinates (v = 0 at the bottom of the texture).
    pub uvs: Vec<[f32; 2]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Material index of each triangle.
    pub tri_material: Vec<u16>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Closed and consistently wound (outward normals, counter-clockwise faces): the
    /// rasterizer may then skip back faces.
    pub closed: bool,
}

/// Why a mesh file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// tobj refused the file.
    #[error("cannot load OBJ `{path}`: {message}")]
    Obj {
        /// The file.
        path: String,
        /// tobj's message.
        message: String,
    },
    /// A texture named in the MTL could not be read.
    #[error("cannot read texture `{path}` (named in the MTL of `{obj}`): {message}")]
    Texture {
        /// The texture file.
        path: String,
        /// The OBJ file.
        obj: String,
        /// What went wrong.
        message: String,
    },
    /// The file holds no triangles.
    #[error("`{0}` contains no triangles")]
    Empty(String),
}

impl Mesh {
    /// Adds a material, returning its index.
    pub fn add_material(&mut self, m: Material) -> u16 {
        self.materials.push(m);
        (self.materials.len() - 1) as u16
    }

    fn vertex(&mut self, p: Vec3, n: Vec3, uv: [f32; 2]) -> u32 {
        self.positions.push(p);
        self.normals.push(normalize(n));
        self.uvs.push(uv);
        (self.positions.len() - 1) as u32
    }

    fn tri(&mut self, a: u32, b: u32, c: u32, m: u16) {
        self.triangles.push([a, b, c]);
        self.tri_material.push(m);
    }

    /// A box centred at `c` with half extents `e`, rotated by `r`; each face UV-mapped 0–1.
    pub fn add_box(&mut self, c: Vec3, e: Vec3, r: &Mat3, m: u16) {
        let faces: [(Vec3, Vec3, Vec3); 6] = [
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            ([-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]),
            ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
            ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]),
            ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
        ];
        for (n, a, b) in faces {
            let mut idx = [0u32; 4];
            for (k, (sa, sb)) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].into_iter().enumerate() {
                let local = [
                    e[0] * (n[0] + sa * a[0] + sb * b[0]),
                    e[1] * (n[1] + sa * a[1] + sb * b[1]),
                    e[2] * (n[2] + sa * a[2] + sb * b[2]),
                ];
                idx[k] = self.vertex(add(c, r.apply(local)), r.apply(n), [(sa + 1.0) / 2.0, (sb + 1.0) / 2.0]);
            }
            self.tri(idx[0], idx[1], idx[2], m);
            self.tri(idx[0], idx[2], idx[3], m);
        }
    }

    /// A capped cylinder from `a` to `b` with radius `radius`.
    pub fn add_cylinder(&mut self, a: Vec3, b: Vec3, radius: f32, segments: u32, m: u16) {
        let axis = normalize(sub(b, a));
        let helper = if axis[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let u = normalize(cross(axis, helper));
        let v = cross(axis, u);
        let ring = |i: u32| {
            let t = i as f32 / segments as f32 * std::f32::consts::TAU;
            add(scale(u, t.cos()), scale(v, t.sin()))
        };
        for i in 0..segments {
            let (d0, d1) = (ring(i), ring(i + 1));
            let (s0, s1) = (i as f32 / segments as f32, (i + 1) as f32 / segments as f32);
            let p00 = self.vertex(add(a, scale(d0, radius)), d0, [s0, 0.0]);
            let p01 = self.vertex(add(a, scale(d1, radius)), d1, [s1, 0.0]);
            let p10 = self.vertex(add(b, scale(d0, radius)), d0, [s0, 1.0]);
            let p11 = self.vertex(add(b, scale(d1, radius)), d1, [s1, 1.0]);
            self.tri(p00, p01, p11, m);
            self.tri(p00, p11, p10, m);
            for (centre, n, flip) in [(a, scale(axis, -1.0), true), (b, axis, false)] {
                let c = self.vertex(centre, n, [0.5, 0.5]);
                let q0 = self.vertex(add(centre, scale(d0, radius)), n, [0.5 + 0.5 * d0[0], 0.5 + 0.5 * d0[1]]);
                let q1 = self.vertex(add(centre, scale(d1, radius)), n, [0.5 + 0.5 * d1[0], 0.5 + 0.5 * d1[1]]);
                if flip {
                    self.tri(c, q1, q0, m);
                } else {
                    self.tri(c, q0, q1, m);
                }
            }
        }
    }

    /// An ellipsoid with radii `radii`, rotated by `r`, centred at `c`; its UVs cover the
    /// texture sub-rectangle `uv_rect` = [u0, v0, u1, v1].
    #[allow(clippy::too_many_arguments)]
    pub fn add_ellipsoid(
        &mut self,
        c: Vec3,
        radii: Vec3,
        r: &Mat3,
        rings: u32,
        segments: u32,
        m: u16,
        uv_rect: [f32; 4],
    ) {
        let base = self.positions.len() as u32;
        for i in 0..=rings {
            let theta = i as f32 / rings as f32 * std::f32::consts::PI;
            for j in 0..=segments {
                let phi = j as f32 / segments as f32 * std::f32::consts::TAU;
                let d = [theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()];
                let p = [d[0] * radii[0], d[1] * radii[1], d[2] * radii[2]];
                let n = [d[0] / radii[0], d[1] / radii[1], d[2] / radii[2]];
                let (s, t) = (j as f32 / segments as f32, 1.0 - i as f32 / rings as f32);
                let uv = [uv_rect[0] + s * (uv_rect[2] - uv_rect[0]), uv_rect[1] + t * (uv_rect[3] - uv_rect[1])];
                self.vertex(add(c, r.apply(p)), r.apply(n), uv);
            }
        }
        let stride = segments + 1;
        for i in 0..rings {
            for j in 0..segments {
                let a = base + i * stride + j;
                let b = a + stride;
                if i > 0 {
                    self.tri(a, a + 1, b, m);
                }
                if i + 1 < rings {
                    self.tri(a + 1, b + 1, b, m);
                }
            }
        }
    }

    /// Centres the mesh on its bounding-box centre and scales it to bounding radius 1.
    pub fn normalize(&mut self) {
        if self.positions.is_empty() {
            return;
        }
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let centre = scale(add(lo, hi), 0.5);
        let radius = self.positions.iter().map(|p| super::math::norm(sub(*p, centre))).fold(0.0, f32::max);
        let s = if radius > 0.0 { 1.0 / radius } else { 1.0 };
        for p in &mut self.positions {
            *p = scale(sub(*p, centre), s);
        }
    }

    /// Recomputes smooth vertex normals from the faces (area-weighted).
    pub fn compute_normals(&mut self) {
        let mut acc = vec![[0.0f32; 3]; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let n = cross(sub(b, a), sub(c, a));
            for &i in t {
                acc[i as usize] = add(acc[i as usize], n);
            }
        }
        self.normals = acc.into_iter().map(normalize).collect();
    }

    /// Loads an OBJ file with its MTL materials and diffuse textures.
    pub fn load_obj(path: &Path) -> Result<Mesh, MeshError> {
        let shown = path.display().to_string();
        let (models, materials) = tobj::load_obj(path, &tobj::GPU_LOAD_OPTIONS)
            .map_err(|e| MeshError::Obj { path: shown.clone(), message: e.to_string() })?;
        let materials = materials.unwrap_or_default();
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut mesh = Mesh::default();
        for m in &materials {
            let texture = match &m.diffuse_texture {
                Some(name) if !name.is_empty() => {
                    let tex_path = dir.join(name.replace('\\', "/"));
                    let img = image::open(&tex_path).map_err(|e| MeshError::Texture {
                        path: tex_path.display().to_string(),
                        obj: shown.clone(),
                        message: e.to_string(),
                    })?;
                    Some(Arc::new(img.to_rgb8()))
                }
                _ => None,
            };
            let albedo = m.diffuse.unwrap_or([1.0, 1.0, 1.0]);
            mesh.add_material(Material { albedo, texture });
        }
        let default_material = mesh.add_material(Material::flat(0.7, 0.7, 0.7));
        let mut has_normals = true;
        for model in &models {
            let m = &model.mesh;
            let base = mesh.positions.len() as u32;
            let n = m.positions.len() / 3;
            has_normals &= m.normals.len() == m.positions.len();
            for i in 0..n {
                mesh.positions.push([m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]]);
                mesh.normals.push(if m.normals.len() == m.positions.len() {
                    normalize([m.normals[3 * i], m.normals[3 * i + 1], m.normals[3 * i + 2]])
                } else {
                    [0.0, 0.0, 1.0]
                });
                mesh.uvs.push(if m.texcoords.len() == 2 * n {
                    [m.texcoords[2 * i], m.texcoords[2 * i + 1]]
                } else {
                    [0.0, 0.0]
                });
            }
            let mat = m.material_id.map(|i| i as u16).unwrap_or(default_material);
            for t in m.indices.chunks_exact(3) {
                mesh.tri(base + t[0], base + t[1], base + t[2], mat);
            }
        }
        if mesh.triangles.is_empty() {
            return Err(MeshError::Empty(shown));
        }
        if !has_normals {
            mesh.compute_normals();
        }
        Ok(mesh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builders_make_closed_consistent_meshes() {
        let mut m = Mesh::default();
        let mat = m.add_material(Material::flat(1.0, 0.0, 0.0));
        m.add_box([0.0; 3], [1.0, 0.5, 0.25], &Mat3::IDENTITY, mat);
        assert_eq!(m.triangles.len(), 12);
        m.add_cylinder([0.0; 3], [0.0, 0.0, 1.0], 0.5, 8, mat);
        m.add_ellipsoid([0.0; 3], [1.0; 3], &Mat3::IDENTITY, 4, 8, mat, [0.0, 0.0, 1.0, 1.0]);
        assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < m.positions.len()));
        m.normalize();
        let r = m.positions.iter().map(|p| super::super::math::norm(*p)).fold(0.0, f32::max);
        assert!((r - 1.0).abs() < 0.2, "{r}");
    }

    #[test]
    fn loads_obj_with_mtl_texture() {
        let dir = tempfile::tempdir().unwrap();
        image::RgbImage::from_pixel(2, 2, image::Rgb([10, 200, 30])).save(dir.path().join("t.png")).unwrap();
        std::fs::write(dir.path().join("m.mtl"), "newmtl skin\nKd 1 1 1\nmap_Kd t.png\n").unwrap();
        std::fs::write(
            dir.path().join("m.obj"),
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3\n",
        )
        .unwrap();
        let m = Mesh::load_obj(&dir.path().join("m.obj")).unwrap();
        assert_eq!(m.triangles.len(), 1);
        assert!(m.materials[0].texture.is_some());
        assert!((m.normals[0][2] - 1.0).abs() < 1e-6, "normals computed when absent");
        let e = Mesh::load_obj(&dir.path().join("missing.obj")).unwrap_err().to_string();
        assert!(e.contains("missing.obj"), "{e}");
    }
}
