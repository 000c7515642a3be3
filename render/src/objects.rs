//! Built-in procedural objects, so everything works with no downloads: a low-texture
//! power drill, a richly textured humanoid figure, and a textured sphere of adjustable
//! triangle count (for benchmarks).

use std::sync::Arc;

use super::math::Mat3;
use super::mesh::{Material, Mesh};
use super::texture::rich_texture;

/// Names of the built-in objects.
pub const OBJECTS: &[&str] = &["drill", "figure", "sphere"];

/// A built-in object by name, normalised to bounding radius 1. `detail` scales the
/// tessellation (1 = default).
pub fn builtin(name: &str, detail: u32, seed: u64) -> Option<Mesh> {
    let detail = detail.max(1);
    let mut mesh = match name {
        "drill" => drill(detail),
        "figure" => figure(detail, seed),
        "sphere" => sphere(detail, seed),
        _ => return None,
    };
    mesh.normalize();
    mesh.closed = true;
    Some(mesh)
}

/// A cordless drill: large uniform regions in a few colours (yellow housing, black grip
/// and battery, grey chuck, steel bit, red trigger), like the paper's low-texture drill.
fn drill(detail: u32) -> Mesh {
    let mut m = Mesh::default();
    let yellow = m.add_material(Material::flat(0.95, 0.75, 0.10));
    let black = m.add_material(Material::flat(0.12, 0.12, 0.13));
    let grey = m.add_material(Material::flat(0.45, 0.45, 0.47));
    let steel = m.add_material(Material::flat(0.75, 0.76, 0.78));
    let red = m.add_material(Material::flat(0.80, 0.12, 0.10));
    let seg = 24 * detail;
    let id = Mat3::IDENTITY;
    // Motor housing along x, the chuck and bit at +x.
    m.add_cylinder([-0.9, 0.9, 0.0], [0.5, 0.9, 0.0], 0.32, seg, yellow);
    m.add_box([-0.75, 0.9, 0.0], [0.2, 0.36, 0.34], &id, black);
    m.add_cylinder([0.5, 0.9, 0.0], [0.85, 0.9, 0.0], 0.2, seg, grey);
    m.add_cylinder([0.85, 0.9, 0.0], [1.5, 0.9, 0.0], 0.04, seg / 2, steel);
    // Grip, slanted, with the trigger in front of it.
    let tilt = Mat3::rotation([0.0, 0.0, 1.0], 0.25);
    m.add_box([-0.35, 0.1, 0.0], [0.18, 0.62, 0.2], &tilt, black);
    m.add_box([-0.05, 0.45, 0.0], [0.06, 0.12, 0.1], &id, red);
    // Battery pack at the bottom.
    m.add_box([-0.4, -0.65, 0.0], [0.45, 0.17, 0.3], &id, yellow);
    m.add_box([-0.4, -0.45, 0.0], [0.4, 0.05, 0.26], &id, black);
    m
}

/// A stocky humanoid (head, torso, pelvis, arms, legs, fists) made of ellipsoids, all
/// covered in a richly detailed procedural skin, like the paper's textured figure.
fn figure(detail: u32, seed: u64) -> Mesh {
    let mut m = Mesh::default();
    let skin = m.add_material(Material { albedo: [1.0; 3], texture: Some(Arc::new(rich_texture(512, seed ^ 0xF1))) });
    let cloth =
        m.add_material(Material { albedo: [0.6, 0.4, 0.9], texture: Some(Arc::new(rich_texture(256, seed ^ 0xC2))) });
    let (rings, segs) = (16 * detail, 24 * detail);
    let rot = |axis: [f32; 3], a: f32| Mat3::rotation(axis, a);
    let z = [0.0, 0.0, 1.0];
    let parts: [([f32; 3], [f32; 3], Mat3, u16); 14] = [
        ([0.0, 1.55, 0.0], [0.26, 0.3, 0.26], Mat3::IDENTITY, skin), // head
        ([0.0, 0.85, 0.0], [0.55, 0.5, 0.32], Mat3::IDENTITY, skin), // chest
        ([0.0, 0.25, 0.0], [0.42, 0.25, 0.28], Mat3::IDENTITY, cloth), // pelvis
        ([-0.72, 0.95, 0.0], [0.2, 0.34, 0.2], rot(z, -0.5), skin),  // upper arms
        ([0.72, 0.95, 0.0], [0.2, 0.34, 0.2], rot(z, 0.5), skin),
        ([-0.95, 0.45, 0.05], [0.17, 0.32, 0.17], rot(z, -0.15), skin), // forearms
        ([0.95, 0.45, 0.05], [0.17, 0.32, 0.17], rot(z, 0.15), skin),
        ([-1.0, 0.1, 0.08], [0.16, 0.14, 0.16], Mat3::IDENTITY, skin), // fists
        ([1.0, 0.1, 0.08], [0.16, 0.14, 0.16], Mat3::IDENTITY, skin),
        ([-0.24, -0.3, 0.0], [0.2, 0.38, 0.2], rot(z, -0.08), cloth), // thighs
        ([0.24, -0.3, 0.0], [0.2, 0.38, 0.2], rot(z, 0.08), cloth),
        ([-0.3, -0.95, 0.0], [0.16, 0.34, 0.16], Mat3::IDENTITY, skin), // shins
        ([0.3, -0.95, 0.0], [0.16, 0.34, 0.16], Mat3::IDENTITY, skin),
        ([0.0, 0.85, 0.25], [0.35, 0.2, 0.12], Mat3::IDENTITY, skin), // pectorals
    ];
    for (i, (c, r, rotation, mat)) in parts.into_iter().enumerate() {
        // Each part uses its own region of the texture, so no two parts look alike.
        let (col, row) = ((i % 4) as f32 * 0.25, (i / 4) as f32 * 0.25);
        m.add_ellipsoid(c, r, &rotation, rings, segs, mat, [col, row, col + 0.25, row + 0.25]);
    }
    m
}

/// A textured UV sphere with about 4096·`detail` triangles (detail 5 ≈ 20k).
fn sphere(detail: u32, seed: u64) -> Mesh {
    let mut m = Mesh::default();
    let skin = m.add_material(Material { albedo: [1.0; 3], texture: Some(Arc::new(rich_texture(512, seed ^ 0x5F))) });
    let n = (32.0 * (detail as f32).sqrt()) as u32;
    m.add_ellipsoid([0.0; 3], [1.0; 3], &Mat3::IDENTITY, n, 2 * n, skin, [0.0, 0.0, 1.0, 1.0]);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_exist_and_scale_with_detail() {
        for name in OBJECTS {
            let m = builtin(name, 1, 1).unwrap();
            assert!(!m.triangles.is_empty(), "{name}");
        }
        assert!(builtin("teapot", 1, 1).is_none());
        let small = builtin("sphere", 1, 1).unwrap().triangles.len();
        let big = builtin("sphere", 10, 1).unwrap().triangles.len();
        assert!(big > 8 * small, "{small} {big}");
        assert!(builtin("figure", 1, 1).unwrap().triangles.len() > 5000);
    }
}
