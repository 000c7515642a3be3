//! `source.render`: a rendered video of a textured object moving in front of a
//! background under a changing light, with exact ground truth.

use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::render::motion::MotionParams;
use crate::render::{RenderedFrame, Scene, SceneParams};
use crate::types::{CoordSeq, FlowSeq, Frame, FrameSeq, Intrinsics, MaskSeq, SeqInfo, Split};

op_params! {
    /// Params of `source.render`.
    pub struct RenderParams {
        /// Built-in object (drill, figure, sphere) or an OBJ file (relative to the graph file).
        object: String = "drill".into(),
        /// Built-in background (office, clutter, plain) or an image file.
        background: String = "office".into(),
        /// Frame size `[width, height]`.
        size: [u32; 2] = [160, 120],
        /// Number of frames.
        frames: usize = 30,
        /// Frame rate recorded with the frames.
        fps: f64 = 5.0,
        /// Horizontal field of view, degrees.
        fov: f32 = 50.0,
        /// Mean rotation speed, degrees per frame.
        rotation_speed: f32 = 3.0,
        /// Side-to-side motion amplitude as a fraction of the free room in view.
        translation_range: f32 = 0.4,
        /// Motion in depth as a fraction of the object distance.
        depth_range: f32 = 0.1,
        /// Object size: its bounding sphere spans this fraction of the image height.
        scale: f32 = 0.75,
        /// Light change over the video: 0 fixed, 1 strong changes of direction and intensity.
        light_variation: f32 = 0.5,
        /// Ambient share of the lighting (1 = flat colours, no shading).
        ambient: f32 = 0.35,
        /// Anti-aliasing: samples per pixel along each axis (1 = off, 2–4 = smoother edges).
        antialias: u32 = 1,
        /// Tessellation multiplier of built-in objects (sphere: about 4096·detail triangles).
        detail: u32 = 1,
        /// Fraction of the frames (from the start) in the train split; the rest are test.
        train_fraction: f64 = 0.5,
        /// Trajectory and texture seed; the node's seed when absent.
        seed: Option<u64> = None,
        /// Name of the video; `<object>-<background>` when absent.
        name: Option<String> = None,
    }
}

impl RenderParams {
    /// The renderer's scene description.
    pub fn scene(&self) -> SceneParams {
        SceneParams {
            object: self.object.clone(),
            background: self.background.clone(),
            size: self.size,
            frames: self.frames,
            fov: self.fov,
            motion: MotionParams {
                rotation_speed: self.rotation_speed,
                translation_range: self.translation_range,
                depth_range: self.depth_range,
                scale: self.scale,
            },
            light_variation: self.light_variation,
            ambient: self.ambient,
            antialias: self.antialias,
            detail: self.detail,
        }
    }

    /// Split of frame `i`.
    pub fn split(&self, i: usize) -> Split {
        if (i as f64) < self.train_fraction * self.frames as f64 {
            Split::Train
        } else {
            Split::Test
        }
    }

    /// The video's name.
    pub fn video_name(&self) -> String {
        self.name.clone().unwrap_or_else(|| {
            format!("{}-{}", stem(&self.object).unwrap_or_default(), stem(&self.background).unwrap_or_default())
        })
    }
}

/// The file stem of an object or background given as a built-in name or a path
/// (`figure` → `figure`, `models/duck.obj` → `duck`).
pub fn stem(name: &str) -> Option<String> {
    std::path::Path::new(name).file_stem().map(|x| x.to_string_lossy().into_owned())
}

/// Frames rendered per chunk: their visibility buffers are kept for the flow of the
/// frame before (16 bytes per pixel each).
const RENDER_CHUNK: usize = 16;

/// Renders a video with ground truth.
pub struct SourceRender;

impl TypedOperator for SourceRender {
    type Params = RenderParams;
    const NAME: &'static str = "source.render";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Renders a video of a textured object (built-in drill, figure or sphere, or an OBJ \
        file) moving smoothly in 6-DoF in front of a background under a changing light, on the CPU, with exact \
        ground truth per frame: object mask, object-coordinate map, forward flow to the next frame and its \
        visibility. Frames are rendered in parallel, each one in parallel over bands of rows.";

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the rendered frames, with train/test splits"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks (255 on the object)"),
            PortSpec::optional("coords", CoordSeq::TYPE, "object-space surface point per pixel, NaN on background"),
            PortSpec::optional("flow", FlowSeq::TYPE, "exact forward flow from each frame to the next"),
            PortSpec::optional("valid", MaskSeq::TYPE, "where that flow is valid (visible in both frames)"),
        ]
    }

    fn check(p: &RenderParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.size[0] < 8 || p.size[1] < 8 || p.size[0] > 8192 || p.size[1] > 8192 {
            issues.push(ParamIssue::at("size", "width and height must be between 8 and 8192"));
        }
        if p.frames == 0 {
            issues.push(ParamIssue::at("frames", "render at least one frame"));
        }
        if !(1.0..=170.0).contains(&p.fov) {
            issues.push(ParamIssue::at("fov", "the field of view must be between 1 and 170 degrees"));
        }
        if !(1..=8).contains(&p.antialias) {
            issues.push(ParamIssue::at("antialias", "use 1 (off) to 8 samples per axis"));
        }
        if !(1..=64).contains(&p.detail) {
            issues.push(ParamIssue::at("detail", "detail must be between 1 and 64"));
        }
        if !(0.0..=1.0).contains(&p.train_fraction) {
            issues.push(ParamIssue::at("train_fraction", "a fraction between 0 and 1"));
        }
        if !(0.0..=1.0).contains(&p.ambient) {
            issues.push(ParamIssue::at("ambient", "a fraction between 0 and 1"));
        }
        if !(p.scale > 0.0 && p.scale <= 2.0) {
            issues.push(ParamIssue::at("scale", "a positive fraction of the image height, at most 2"));
        }
        if !(p.fps.is_finite() && p.fps > 0.0) {
            issues.push(ParamIssue::at("fps", "a positive frame rate"));
        }
        issues
    }

    fn uses_seed(p: &RenderParams) -> bool {
        // The node's seed only when the `seed` param is unset.
        p.seed.is_none()
    }

    fn run(p: &RenderParams, _inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seed = p.seed.unwrap_or_else(|| ctx.seed());
        let scene = Scene::build(&p.scene(), seed, &ctx.resolve_path(std::path::Path::new("."))).map_err(|e| {
            OpError::with_help(e.to_string(), "use a built-in name or a path relative to the graph file")
        })?;
        let with_flow = ctx.output_wanted("flow") || ctx.output_wanted("valid");
        let bar = ctx.progress(p.frames, "rendering");
        let rendered = scene
            .render_all(with_flow, RENDER_CHUNK, &|| bar.inc(1), &|| ctx.check_cancelled().is_err())
            .ok_or(OpError::Cancelled)?;
        bar.finish_and_clear();
        Ok(outputs(p, &scene, rendered, with_flow))
    }
}

/// Packs rendered frames into the operator's output values.
fn outputs(p: &RenderParams, scene: &Scene, rendered: Vec<RenderedFrame>, with_flow: bool) -> Outputs {
    let n = rendered.len();
    let c = &scene.camera;
    let info = SeqInfo {
        name: p.video_name(),
        object: stem(&p.object),
        background: stem(&p.background),
        camera: Some(Intrinsics { fx: c.fx.into(), fy: c.fy.into(), cx: c.cx.into(), cy: c.cy.into() }),
    };
    let mut frames = Vec::with_capacity(n);
    let mut masks = Vec::with_capacity(n);
    let mut coords = Vec::with_capacity(n);
    let mut fields = Vec::with_capacity(n);
    let mut valid = Vec::with_capacity(n);
    for (i, r) in rendered.into_iter().enumerate() {
        frames.push(Frame { index: i, image: Arc::new(r.rgb), split: Some(p.split(i)) });
        masks.push(Arc::new(r.mask));
        coords.push(Arc::new(r.coords));
        if let Some((f, v)) = r.flow {
            fields.push(Arc::new(f));
            valid.push(Arc::new(v));
        }
    }
    let pairs = fields.len();
    let mut out = Outputs::new()
        .with("frames", Value::new(FrameSeq { frames, fps: Some(p.fps), info }))
        .with("masks", Value::new(MaskSeq { indices: (0..n).collect(), masks }))
        .with(
            "coords",
            Value::new(CoordSeq {
                indices: (0..n).collect(),
                maps: coords,
                splits: (0..n).map(|i| Some(p.split(i))).collect(),
            }),
        );
    if with_flow {
        out.set("flow", Value::new(FlowSeq { from: (0..pairs).collect(), to: (1..=pairs).collect(), fields }));
        out.set("valid", Value::new(MaskSeq { indices: (0..pairs).collect(), masks: valid }));
    }
    out
}
