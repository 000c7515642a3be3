//! The CPU software renderer behind `source.render`: textured meshes (built-in
//! procedural objects or OBJ + MTL files) moving in 6-DoF in front of a background under
//! a changing light, with exact ground truth — mask, object coordinates, forward flow and
//! its validity — for every frame.
//!
//! Pipeline per frame: [`motion`] gives the pose and light, [`raster::visibility`] the
//! z-buffer (parallel over bands of rows), [`raster::shade`] the image, and
//! [`raster::mask_and_coords`] / [`raster::flow_to_next`] the truth.

pub mod math;
pub mod mesh;
pub mod motion;
pub mod objects;
pub mod raster;
pub mod texture;

use std::path::Path;

use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

use descry_vision::{CoordMap, FlowField};
use math::{Camera, Pose};
use mesh::{Mesh, MeshError};
use motion::{Light, MotionParams};
use raster::Shading;

/// Everything that defines a rendered video.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneParams {
    /// A built-in object (`drill`, `figure`, `sphere`) or the path of an OBJ file.
    pub object: String,
    /// A built-in background (`office`, `clutter`, `plain`) or the path of an image.
    pub background: String,
    /// Frame size `[width, height]`.
    pub size: [u32; 2],
    /// Number of frames.
    pub frames: usize,
    /// Horizontal field of view in degrees.
    pub fov: f32,
    /// Object motion.
    pub motion: MotionParams,
    /// How much the light moves and changes intensity over the video (0 = fixed light).
    pub light_variation: f32,
    /// Ambient share of the lighting (1 = flat, unshaded colours).
    pub ambient: f32,
    /// Supersampling anti-aliasing: samples per pixel along each axis (1 = off).
    pub antialias: u32,
    /// Tessellation multiplier of the built-in objects.
    pub detail: u32,
}

impl Default for SceneParams {
    fn default() -> Self {
        SceneParams {
            object: "drill".into(),
            background: "office".into(),
            size: [160, 120],
            frames: 30,
            fov: 50.0,
            motion: MotionParams::default(),
            light_variation: 0.5,
            ambient: 0.35,
            antialias: 1,
            detail: 1,
        }
    }
}

/// Why a scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The mesh file is unusable.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The background image is unusable.
    #[error("cannot read background image `{path}`: {message}")]
    Background {
        /// The image file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A name that is neither built in nor an existing file.
    #[error("{what} `{name}` is neither built in ({builtins}) nor an existing file")]
    Unknown {
        /// `object` or `background`.
        what: &'static str,
        /// The name given.
        name: String,
        /// The built-in names.
        builtins: String,
    },
}

/// A scene ready to render: mesh, camera, background, and per-frame poses and lights.
pub struct Scene {
    /// The object.
    pub mesh: Mesh,
    /// The camera.
    pub camera: Camera,
    /// The background (camera size).
    pub background: RgbImage,
    /// Object pose per frame.
    pub poses: Vec<Pose>,
    /// Light per frame.
    pub lights: Vec<Light>,
    /// Ambient share of the lighting.
    pub ambient: f32,
    /// Samples per pixel along each axis.
    pub antialias: u32,
}

/// One rendered frame with its ground truth.
pub struct RenderedFrame {
    /// The image.
    pub rgb: RgbImage,
    /// Object mask (255 on the object).
    pub mask: GrayImage,
    /// Object-space surface point per pixel (NaN on background).
    pub coords: CoordMap,
    /// Flow to the next frame and its validity (none for the last frame).
    pub flow: Option<(FlowField, GrayImage)>,
}

impl Scene {
    /// Builds the scene; relative file names are resolved against `base`.
    pub fn build(p: &SceneParams, seed: u64, base: &Path) -> Result<Scene, SceneError> {
        let [w, h] = p.size;
        let camera = Camera::with_fov(w, h, p.fov);
        let mesh = match objects::builtin(&p.object, p.detail, seed) {
            Some(m) => m,
            None => {
                let path = base.join(&p.object);
                if !path.is_file() {
                    return Err(SceneError::Unknown {
                        what: "object",
                        name: p.object.clone(),
                        builtins: objects::OBJECTS.join(", "),
                    });
                }
                let mut m = Mesh::load_obj(&path)?;
                m.normalize();
                m
            }
        };
        let background = match texture::background(&p.background, w, h, seed ^ 0xB6) {
            Some(b) => b,
            None => {
                let path = base.join(&p.background);
                if !path.is_file() {
                    return Err(SceneError::Unknown {
                        what: "background",
                        name: p.background.clone(),
                        builtins: texture::BACKGROUNDS.join(", "),
                    });
                }
                let img = image::open(&path)
                    .map_err(|e| SceneError::Background { path: path.display().to_string(), message: e.to_string() })?;
                image::imageops::resize(&img.to_rgb8(), w, h, image::imageops::FilterType::Triangle)
            }
        };
        Ok(Scene {
            poses: motion::trajectory(p.frames, &camera, &p.motion, seed),
            lights: motion::lights(p.frames, p.light_variation, seed),
            mesh,
            camera,
            background,
            ambient: p.ambient.clamp(0.0, 1.0),
            antialias: p.antialias.max(1),
        })
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.poses.len()
    }

    /// Renders frame `t` and all of its ground truth.
    pub fn render(&self, t: usize) -> RenderedFrame {
        self.render_frame(t, true)
    }

    /// Renders frame `t`; the flow to the next frame (an extra visibility pass) only when
    /// `with_flow`.
    pub fn render_frame(&self, t: usize, with_flow: bool) -> RenderedFrame {
        let own = self.visibility(t);
        let next = (with_flow && t + 1 < self.frames()).then(|| self.visibility(t + 1));
        self.finish(t, &own, next.as_ref())
    }

    /// The one-sample-per-pixel visibility of frame `t` (the ground truth's basis).
    pub fn visibility(&self, t: usize) -> raster::VisBuffer {
        raster::visibility(&self.mesh, &self.poses[t], &self.camera, 1)
    }

    /// Shades frame `t` and derives its truth from its visibility `own` and, for the flow,
    /// the visibility of frame `t + 1`.
    pub fn finish(&self, t: usize, own: &raster::VisBuffer, next: Option<&raster::VisBuffer>) -> RenderedFrame {
        let pose = &self.poses[t];
        let shading = Shading { light: self.lights[t], ambient: self.ambient, background: &self.background };
        let rgb = if self.antialias > 1 {
            let vis = raster::visibility(&self.mesh, pose, &self.camera, self.antialias);
            raster::shade(&self.mesh, pose, &vis, self.antialias, &shading)
        } else {
            raster::shade(&self.mesh, pose, own, 1, &shading)
        };
        let (mask, coords) = raster::mask_and_coords(&self.mesh, own);
        let flow = next.map(|n| raster::flow_to_next(&coords, &self.poses[t + 1], n, &self.camera));
        RenderedFrame { rgb, mask, coords, flow }
    }

    /// Renders every frame in parallel, in chunks of `chunk` frames whose visibility
    /// buffers are computed once and shared between a frame and the flow of the frame
    /// before it. `done` is called once per finished frame; when `cancelled` turns true the
    /// render stops with `None`.
    pub fn render_all(
        &self,
        with_flow: bool,
        chunk: usize,
        done: &(dyn Fn() + Sync),
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<RenderedFrame>> {
        use rayon::prelude::*;
        let n = self.frames();
        let chunk = chunk.max(1);
        let mut out = Vec::with_capacity(n);
        let mut start = 0;
        while start < n {
            if cancelled() {
                return None;
            }
            let end = (start + chunk).min(n);
            let vis_end = if with_flow { (end + 1).min(n) } else { end };
            let vis: Vec<raster::VisBuffer> = (start..vis_end).into_par_iter().map(|t| self.visibility(t)).collect();
            let frames: Vec<RenderedFrame> = (start..end)
                .into_par_iter()
                .map(|t| {
                    let next = if with_flow { vis.get(t + 1 - start) } else { None };
                    let f = self.finish(t, &vis[t - start], next);
                    done();
                    f
                })
                .collect();
            out.extend(frames);
            start = end;
        }
        Some(out)
    }
}
