//! The renderer's ground truth is right: flow warps frames onto each other, flow and
//! coordinate maps agree, masks are the non-NaN region of the coordinate maps, and a
//! plane under a known motion gives the analytic flow.

use std::path::Path;

use descry_operators::render::math::{Camera, Mat3, Pose};
use descry_operators::render::mesh::{Material, Mesh};
use descry_operators::render::motion::Light;
use descry_operators::render::texture::rich_texture;
use descry_operators::render::{RenderedFrame, Scene, SceneParams};
use image::RgbImage;

fn scene(object: &str, light_variation: f32, ambient: f32) -> Scene {
    scene_aa(object, light_variation, ambient, 1)
}

fn scene_aa(object: &str, light_variation: f32, ambient: f32, antialias: u32) -> Scene {
    let p = SceneParams {
        object: object.into(),
        background: "office".into(),
        size: [160, 120],
        frames: 6,
        light_variation,
        ambient,
        antialias,
        ..SceneParams::default()
    };
    Scene::build(&p, 42, Path::new(".")).unwrap()
}

/// Bilinear sample of an RGB image at continuous pixel coordinates (centres at +0.5).
fn sample(img: &RgbImage, u: f32, v: f32) -> Option<[f32; 3]> {
    let (x, y) = (u - 0.5, v - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= img.width() as f32 || y0 + 1.0 >= img.height() as f32 {
        return None;
    }
    let (fx, fy) = (x - x0, y - y0);
    let p = |dx: u32, dy: u32| img.get_pixel(x0 as u32 + dx, y0 as u32 + dy).0.map(f32::from);
    let (a, b, c, d) = (p(0, 0), p(1, 0), p(0, 1), p(1, 1));
    Some(std::array::from_fn(|k| (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy))
}

/// Pixels that are valid and whose 3×3 neighbourhood is object and valid (away from edges).
fn interior(f: &RenderedFrame) -> Vec<(u32, u32)> {
    let (_, valid) = f.flow.as_ref().unwrap();
    let (w, h) = f.mask.dimensions();
    let mut out = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let ok = (-1i32..=1).all(|dy| {
                (-1i32..=1).all(|dx| {
                    let (xx, yy) = ((x as i32 + dx) as u32, (y as i32 + dy) as u32);
                    f.mask.get_pixel(xx, yy).0[0] == 255 && valid.get_pixel(xx, yy).0[0] == 255
                })
            });
            if ok {
                out.push((x, y));
            }
        }
    }
    out
}

fn warp_psnr(s: &Scene) -> f64 {
    let frames: Vec<RenderedFrame> = (0..s.frames()).map(|t| s.render(t)).collect();
    let mut se = 0.0f64;
    let mut n = 0usize;
    for t in 0..frames.len() - 1 {
        let (flow, _) = frames[t].flow.as_ref().unwrap();
        for (x, y) in interior(&frames[t]) {
            let [dx, dy] = flow.get(x, y);
            let Some(warped) = sample(&frames[t + 1].rgb, x as f32 + 0.5 + dx, y as f32 + 0.5 + dy) else { continue };
            let orig = frames[t].rgb.get_pixel(x, y).0.map(f32::from);
            se += (0..3).map(|k| f64::from(warped[k] - orig[k]).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    assert!(n > 3 * 1000, "too few interior pixels: {n}");
    10.0 * (255.0f64.powi(2) / (se / n as f64)).log10()
}

#[test]
fn warping_the_next_frame_back_by_gt_flow_reproduces_the_frame() {
    // Constant light and no directional shading: colour moves with the surface.
    // Anti-aliased, so that edges between colours are not stair-cased differently per frame.
    let drill = warp_psnr(&scene_aa("drill", 0.0, 1.0, 4));
    let figure = warp_psnr(&scene_aa("figure", 0.0, 1.0, 4));
    eprintln!("warp PSNR: drill {drill:.1} dB, figure {figure:.1} dB");
    assert!(drill > 30.0, "drill PSNR {drill:.1} dB");
    assert!(figure > 30.0, "figure PSNR {figure:.1} dB");
}

#[test]
fn masks_are_the_non_nan_region_and_flow_agrees_with_coords() {
    let s = scene("figure", 0.5, 0.35);
    let frames: Vec<RenderedFrame> = (0..s.frames()).map(|t| s.render(t)).collect();
    for f in &frames {
        for (x, y, m) in f.mask.enumerate_pixels() {
            assert_eq!(m.0[0] == 255, f.coords.get(x, y).is_some(), "mask/coords disagree at {x},{y}");
        }
    }
    assert!(frames.last().unwrap().flow.is_none(), "the last frame has no next frame");
    let mut checked = 0;
    for t in 0..frames.len() - 1 {
        let (flow, _) = frames[t].flow.as_ref().unwrap();
        for (x, y) in interior(&frames[t]) {
            let [dx, dy] = flow.get(x, y);
            let (u, v) = ((x as f32 + 0.5 + dx).floor() as u32, (y as f32 + 0.5 + dy).floor() as u32);
            let a = frames[t].coords.get(x, y).unwrap();
            let b = frames[t + 1].coords.get(u, v).expect("a valid match lands on the object");
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            assert!(d < 0.05, "surface points differ by {d} at {x},{y} (frame {t})");
            checked += 1;
        }
    }
    assert!(checked > 2000);
}

#[test]
fn occluded_and_leaving_pixels_are_invalid() {
    let s = scene("figure", 0.0, 0.35);
    let f = s.render(0);
    let (flow, valid) = f.flow.as_ref().unwrap();
    let (w, h) = f.mask.dimensions();
    let mut invalid_object = 0;
    for y in 0..h {
        for x in 0..w {
            if f.mask.get_pixel(x, y).0[0] == 255 && valid.get_pixel(x, y).0[0] == 0 {
                invalid_object += 1;
            }
            if f.mask.get_pixel(x, y).0[0] == 0 {
                assert_eq!(flow.get(x, y), [0.0, 0.0], "static background");
            }
        }
    }
    assert!(invalid_object > 0, "a rotating figure hides some of its own surface between frames");
}

#[test]
fn a_plane_under_known_motion_gives_the_analytic_flow() {
    let (w, h) = (160u32, 120u32);
    let camera = Camera::with_fov(w, h, 60.0);
    let mut mesh = Mesh::default();
    let m = mesh.add_material(Material { albedo: [1.0; 3], texture: Some(std::sync::Arc::new(rich_texture(64, 3))) });
    mesh.add_box([0.0, 0.0, 0.0], [2.0, 2.0, 0.001], &Mat3::IDENTITY, m);
    let p0 = Pose { r: Mat3::rotation([0.3, 1.0, 0.1], 0.2), t: [0.1, -0.05, 3.0] };
    let p1 = Pose { r: Mat3::rotation([0.0, 1.0, 0.2], 0.28), t: [0.18, 0.0, 3.2] };
    let light = Light { direction: [0.0, 0.0, -1.0], intensity: 1.0 };
    let s = Scene {
        mesh,
        camera,
        background: RgbImage::new(w, h),
        poses: vec![p0, p1],
        lights: vec![light; 2],
        ambient: 1.0,
        antialias: 1,
    };
    let f = s.render(0);
    let (flow, _) = f.flow.as_ref().unwrap();
    // The plane's front face z = +0.001 in object space: normal n, point q, both in camera space.
    // The face turned towards the camera: its normal has a negative camera z.
    let (mut n, mut q) = (p0.r.apply([0.0, 0.0, 1.0]), p0.apply([0.0, 0.0, 0.001]));
    if n[2] > 0.0 {
        n = n.map(|c| -c);
        q = p0.apply([0.0, 0.0, -0.001]);
    }
    let inv_r = |v: [f32; 3]| {
        let r = p0.r.0;
        [0, 1, 2].map(|j| (0..3).map(|i| r[i][j] * v[i]).sum::<f32>())
    };
    let mut worst = 0.0f32;
    let mut count = 0;
    for y in 0..h {
        for x in 0..w {
            if f.mask.get_pixel(x, y).0[0] == 0 {
                continue;
            }
            let ray = [(x as f32 + 0.5 - camera.cx) / camera.fx, (y as f32 + 0.5 - camera.cy) / camera.fy, 1.0];
            let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            let s_ = dot(q, n) / dot(ray, n);
            let hit = ray.map(|c| c * s_);
            let obj = inv_r([hit[0] - p0.t[0], hit[1] - p0.t[1], hit[2] - p0.t[2]]);
            if obj[0].abs() > 1.95 || obj[1].abs() > 1.95 {
                continue; // the box's rim, not its face
            }
            let [u, v] = camera.project(p1.apply(obj));
            let analytic = [u - (x as f32 + 0.5), v - (y as f32 + 0.5)];
            let got = flow.get(x, y);
            worst = worst.max((got[0] - analytic[0]).abs().max((got[1] - analytic[1]).abs()));
            count += 1;
        }
    }
    assert!(count > 3000, "{count}");
    assert!(worst < 0.02, "max deviation from the analytic flow: {worst} px");
}

#[test]
fn correspondences_from_coordinates_agree_with_the_flow() {
    let s = scene("figure", 0.5, 0.35);
    let (f0, f1) = (s.render(0), s.render(1));
    let (flow, _) = f0.flow.as_ref().unwrap();
    let queries = interior(&f0).into_iter().map(|(x, y)| [x, y]).collect::<Vec<_>>();
    let found = descry_operators::truth::correspondences(&f0.coords, &f1.coords, &queries, 1.5);
    let mut far = 0;
    for (q, m) in queries.iter().zip(&found) {
        let m = m.expect("interior valid pixels are visible in the next frame");
        let [dx, dy] = flow.get(q[0], q[1]);
        let (ex, ey) = (q[0] as f32 + 0.5 + dx, q[1] as f32 + 0.5 + dy);
        let err = ((m[0] as f32 + 0.5 - ex).powi(2) + (m[1] as f32 + 0.5 - ey).powi(2)).sqrt();
        if err > 1.0 {
            far += 1;
        }
    }
    assert!(far * 100 < queries.len(), "{far} of {} matches more than 1 px from the flow", queries.len());
}
