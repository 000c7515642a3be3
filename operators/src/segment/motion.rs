//! `segment.motion`: a classical, model-free segmenter of the moving object in front of a
//! static camera — dense-flow magnitude (DIS) and difference to a median background,
//! cleaned by morphology, largest component and hole filling.

use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use image::{GrayImage, RgbImage};
use opencv::core::Mat;
use opencv::prelude::*;

use super::Cleanup;
use crate::cv::{self, cv_error};
use crate::types::{FrameSeq, MaskSeq};

op_params! {
    /// Params of `segment.motion`.
    pub struct MotionSegParams {
        /// Foreground where a pixel's colour differs from the background by more than this (max over R, G, B; 0–255).
        threshold: f32 = 12.0,
        /// Background re-estimation rounds: each takes the median only over frames where the pixel was background.
        refine: usize = 2,
        /// Frames sampled to estimate the background (evenly spread).
        background_samples: usize = 40,
        /// Also mark pixels whose dense flow (OpenCV DIS) to the next frame exceeds `min_motion` pixels.
        use_flow: bool = false,
        /// Motion threshold in pixels when `use_flow` is on.
        min_motion: f32 = 1.0,
        /// Radius of the opening that removes specks, pixels.
        open_radius: i32 = 1,
        /// Radius of the closing that bridges gaps, pixels.
        close_radius: i32 = 2,
        /// Keep only the largest connected component (the dominant object).
        largest_component: bool = true,
        /// Fill holes inside the object.
        fill_holes: bool = true,
    }
}

/// Moving-object segmentation without a model.
pub struct SegmentMotion;

impl TypedOperator for SegmentMotion {
    type Params = MotionSegParams;
    const NAME: &'static str = "segment.motion";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Segments the dominant moving object without a model, for a static camera: background \
        subtraction against a per-pixel median background that is re-estimated from the frames where each pixel was \
        background (so an object that lingers does not end up in it), optionally OR-ed with dense-flow motion (OpenCV \
        DIS), then opening, closing, the largest component and hole filling. The default when no model is present.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn check(p: &MotionSegParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.threshold.is_nan() || p.threshold <= 0.0 {
            issues.push(ParamIssue::at("threshold", "`threshold` must be positive"));
        }
        if p.min_motion.is_nan() || p.min_motion <= 0.0 {
            issues.push(ParamIssue::at("min_motion", "`min_motion` must be positive"));
        }
        if p.background_samples < 3 {
            issues.push(ParamIssue::at("background_samples", "use at least 3 frames for the background"));
        }
        if p.open_radius < 0 || p.close_radius < 0 {
            issues.push(ParamIssue::at("open_radius", "radii must not be negative"));
        }
        issues
    }

    fn run(p: &MotionSegParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let truth = inputs.optional::<MaskSeq>("truth")?;
        if frames.len() < 3 {
            return Err(OpError::with_help(
                "segment.motion needs at least three frames",
                "give the source more frames",
            ));
        }
        let cleanup = Cleanup {
            open_radius: p.open_radius,
            close_radius: p.close_radius,
            largest_component: p.largest_component,
            fill_holes: p.fill_holes,
        };
        let images: Vec<&RgbImage> = frames.frames.iter().map(|f| f.image.as_ref()).collect();
        let step = images.len().div_ceil(p.background_samples.max(1)).max(1);
        let sampled: Vec<usize> = (0..images.len()).step_by(step).collect();
        let mut background = median_background(&images, &sampled, None);
        for _ in 0..p.refine {
            let fg: Vec<GrayImage> =
                ctx.map_items(&sampled, "background", |_, &i| Ok(difference(images[i], &background, p.threshold)))?;
            background = median_background(&images, &sampled, Some(&fg));
        }
        let motion: Vec<Option<crate::types::FlowField>> = if p.use_flow {
            opencv::core::set_num_threads(1).map_err(|e| cv_error("set its thread count", e))?;
            let grays = ctx.map_items(&images, "grey", |_, f| cv::gray(f))?;
            let n = grays.len();
            ctx.map_items(&grays, "motion", |i, g| {
                dis_flow(g, if i + 1 < n { &grays[i + 1] } else { &grays[i - 1] }).map(Some)
            })?
        } else {
            vec![None; images.len()]
        };
        let masks = ctx.map_items(&images, "segmenting", |i, img| {
            let mut raw = difference(img, &background, p.threshold);
            if let Some(flow) = &motion[i] {
                for (x, y, px) in raw.enumerate_pixels_mut() {
                    let [dx, dy] = flow.get(x, y);
                    if dx * dx + dy * dy > p.min_motion * p.min_motion {
                        px.0[0] = 255;
                    }
                }
            }
            super::clean(&raw, &cleanup)
        })?;
        super::finish(masks, frames, truth, ctx)
    }
}

/// 255 where `img` differs from `background` by more than `threshold` in some channel.
fn difference(img: &RgbImage, background: &RgbImage, threshold: f32) -> GrayImage {
    GrayImage::from_fn(img.width(), img.height(), |x, y| {
        let (a, b) = (img.get_pixel(x, y).0, background.get_pixel(x, y).0);
        let d = (0..3).map(|c| (f32::from(a[c]) - f32::from(b[c])).abs()).fold(0.0, f32::max);
        image::Luma([if d > threshold { 255 } else { 0 }])
    })
}

/// Per-pixel, per-channel median over the `sampled` frames; with `foreground` masks (one
/// per sampled frame) only over the frames where the pixel was background, if any.
fn median_background(images: &[&RgbImage], sampled: &[usize], foreground: Option<&[GrayImage]>) -> RgbImage {
    let (w, h) = images[0].dimensions();
    let mut vals: [Vec<u8>; 3] = Default::default();
    RgbImage::from_fn(w, h, |x, y| {
        for v in &mut vals {
            v.clear();
        }
        let collect = |vals: &mut [Vec<u8>; 3], only_background: bool| {
            for (k, &i) in sampled.iter().enumerate() {
                if only_background && foreground.is_some_and(|f| f[k].get_pixel(x, y).0[0] > 127) {
                    continue;
                }
                let px = images[i].get_pixel(x, y).0;
                for c in 0..3 {
                    vals[c].push(px[c]);
                }
            }
        };
        collect(&mut vals, true);
        if vals[0].is_empty() {
            collect(&mut vals, false);
        }
        let mut out = [0u8; 3];
        for c in 0..3 {
            vals[c].sort_unstable();
            out[c] = vals[c][vals[c].len() / 2];
        }
        image::Rgb(out)
    })
}

fn dis_flow(a: &GrayImage, b: &GrayImage) -> Result<crate::types::FlowField, OpError> {
    let mut dis = opencv::video::DISOpticalFlow::create(opencv::video::DISOpticalFlow_PRESET_FAST)
        .map_err(|e| cv_error("create DIS", e))?;
    let mut flow = Mat::default();
    dis.calc(&cv::gray_mat(a)?, &cv::gray_mat(b)?, &mut flow).map_err(|e| cv_error("compute flow", e))?;
    cv::flow_from_mat(&flow)
}
