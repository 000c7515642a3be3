//! Optical flow: one family of operators with the same ports (`frames`, optional `masks`
//! → `flow`, `valid`), swappable by editing `op:`. OpenCV computes the flow of each
//! consecutive frame pair; this module holds what all of them share — masking, the
//! forward–backward consistency check, the check that validity masks belong to a flow, `.flo`
//! writing, and item parallelism over pairs (OpenCV's own threading is turned off so the
//! pairs, not OpenCV, use the cores).
//! `flow.compose` chains any of their outputs into flow between frames further apart.

pub mod compose;
pub mod deepflow;
pub mod dis;
pub mod farneback;
pub mod flownet;
pub mod tvl1;

use std::sync::Arc;

use descry_graph::{Inputs, NodeContext, OpError, Outputs, PortSpec, TypedValue, Value};
use image::GrayImage;
use opencv::core::Mat;

use crate::cv::{self, cv_error, MatRef};
use crate::types::{FlowField, FlowSeq, FrameSeq, MaskSeq};

/// Declares a flow operator's params: its own fields plus the options every flow
/// operator shares (masking, forward–backward check, `.flo` output).
#[macro_export]
macro_rules! flow_params {
    ($(#[doc = $sdoc:literal])* pub struct $name:ident { $($body:tt)* }) => {
        $crate::flow_params_impl! { $(#[doc = $sdoc])* $name { $($body)* } }
    };
}

/// Implementation detail of [`flow_params!`].
#[doc(hidden)]
#[macro_export]
macro_rules! flow_params_impl {
    ($(#[doc = $sdoc:literal])* $name:ident { $($body:tt)* }) => {
        descry_graph::op_params! {
            $(#[doc = $sdoc])*
            pub struct $name {
                $($body)*
                /// Compute the flow on masked frames (background set to black), as the paper does; needs `masks`.
                masked: bool = false,
                /// Check forward–backward consistency: a pixel is valid when the backward flow at its target brings it back within `fb_threshold` (doubles the cost).
                fb_check: bool = true,
                /// Largest forward–backward round-trip error of a valid pixel, in pixels.
                fb_threshold: f32 = 1.0,
                /// Also write every field as a Middlebury `.flo` file in the node's folder.
                write_flo: bool = false,
            }
        }

        impl $name {
            /// The options shared by every flow operator.
            pub fn common(&self) -> $crate::flow::FlowCommon {
                $crate::flow::FlowCommon {
                    masked: self.masked,
                    fb_check: self.fb_check,
                    fb_threshold: self.fb_threshold,
                    write_flo: self.write_flo,
                }
            }
        }
    };
}

/// Options every flow operator has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlowCommon {
    /// Compute on masked frames.
    pub masked: bool,
    /// Run the forward–backward check.
    pub fb_check: bool,
    /// Its threshold in pixels.
    pub fb_threshold: f32,
    /// Write `.flo` files.
    pub write_flo: bool,
}

/// Checks of the shared options (call from each operator's `check`).
pub fn check_common(c: &FlowCommon) -> Vec<descry_graph::ParamIssue> {
    if c.fb_threshold > 0.0 && c.fb_threshold.is_finite() {
        Vec::new()
    } else {
        vec![descry_graph::ParamIssue::at("fb_threshold", "`fb_threshold` must be a positive number of pixels")]
    }
}

/// The input ports of every flow operator.
pub fn inputs() -> Vec<PortSpec> {
    vec![
        PortSpec::new("frames", FrameSeq::TYPE, "the frames; flow is computed for each consecutive pair"),
        PortSpec::optional("masks", MaskSeq::TYPE, "object masks, one per frame (needed with `masked: true`)"),
    ]
}

/// The output ports of every flow operator.
pub fn outputs() -> Vec<PortSpec> {
    vec![
        PortSpec::new("flow", FlowSeq::TYPE, "flow from each frame to the next"),
        PortSpec::optional("valid", MaskSeq::TYPE, "255 where the flow passed the checks (target in view, consistent)"),
    ]
}

/// A dense two-frame flow method on 8-bit grey images.
pub trait FlowMethod: Sync {
    /// The flow from `a` to `b` as a CV_32FC2 `Mat`.
    fn compute(&self, a: &MatRef, b: &MatRef) -> opencv::Result<Mat>;
}

impl<F: Fn(&MatRef, &MatRef) -> opencv::Result<Mat> + Sync> FlowMethod for F {
    fn compute(&self, a: &MatRef, b: &MatRef) -> opencv::Result<Mat> {
        self(a, b)
    }
}

/// Runs `method` over every consecutive pair of the input frames, in parallel.
pub fn run(
    common: &FlowCommon,
    inputs: &Inputs,
    ctx: &NodeContext,
    method: &dyn FlowMethod,
) -> Result<Outputs, OpError> {
    let frames = inputs.get::<FrameSeq>("frames")?;
    let masks = inputs.optional::<MaskSeq>("masks")?;
    if frames.len() < 2 {
        return Err(OpError::with_help(
            format!("flow needs at least two frames, got {}", frames.len()),
            "give the source more frames",
        ));
    }
    if common.masked && masks.is_none() {
        return Err(OpError::with_help(
            "`masked: true` needs the `masks` input",
            "wire `masks` (e.g. from a segment.* node) or set `masked: false`",
        ));
    }
    let frame_masks = masks.map(|m| crate::frames::masks_of_frames(frames, m)).transpose()?;
    // Masked frames only with `masked` (checked above to come with masks).
    let applied = frame_masks.as_ref().filter(|_| common.masked);
    // Our pairs are the parallel items; OpenCV's own pool would only oversubscribe the cores.
    opencv::core::set_num_threads(1).map_err(|e| cv_error("set its thread count", e))?;
    let grays = ctx.map_items(&frames.frames, "grey", |i, f| {
        let mut g = cv::gray(&f.image)?;
        if let Some(ms) = applied {
            for (p, k) in g.pixels_mut().zip(ms[i].pixels()) {
                if k.0[0] < 128 {
                    p.0[0] = 0;
                }
            }
        }
        Ok(g)
    })?;
    let pairs: Vec<usize> = (0..frames.len() - 1).collect();
    let dir = if common.write_flo { Some(ctx.artifact_dir()?.join("flow")) } else { None };
    let results = ctx.map_items(&pairs, "flow", |_, &i| {
        let (a, b) = (cv::gray_mat(&grays[i])?, cv::gray_mat(&grays[i + 1])?);
        let forward = cv::flow_from_mat(&method.compute(&a, &b).map_err(|e| cv_error("compute flow", e))?)?;
        let valid = if !common.fb_check && !ctx.output_wanted("valid") {
            None
        } else if common.fb_check {
            let backward =
                cv::flow_from_mat(&method.compute(&b, &a).map_err(|e| cv_error("compute backward flow", e))?)?;
            Some(consistency(&forward, Some(&backward), common.fb_threshold))
        } else {
            Some(consistency(&forward, None, common.fb_threshold))
        };
        if let Some(dir) = &dir {
            let path = dir.join(format!("{:06}.flo", frames.frames[i].index));
            descry_graph::rundir::write_atomic(&path, &crate::dataset::flo::encode(&forward))
                .map_err(|e| OpError::io("write", &path, e))?;
        }
        Ok((Arc::new(forward), valid.map(Arc::new)))
    })?;
    let (fields, valid): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    let from: Vec<usize> = pairs.iter().map(|&i| frames.frames[i].index).collect();
    let to: Vec<usize> = pairs.iter().map(|&i| frames.frames[i + 1].index).collect();
    let mut out = Outputs::new().with("flow", Value::new(FlowSeq { from: from.clone(), to, fields }));
    // Validity is computed whenever it is consumed or the check was asked for.
    if let Some(masks) = valid.into_iter().collect::<Option<Vec<_>>>() {
        out.set("valid", Value::new(MaskSeq { indices: from, masks }));
    }
    Ok(out)
}

/// Validity of a forward flow: its target must be inside the image and, with a backward
/// flow, the backward flow sampled (bilinearly) at the target must lead back to within
/// `threshold` pixels of the start.
pub fn consistency(forward: &FlowField, backward: Option<&FlowField>, threshold: f32) -> GrayImage {
    let (w, h) = (forward.width, forward.height);
    GrayImage::from_fn(w, h, |x, y| {
        let [dx, dy] = forward.get(x, y);
        let (tx, ty) = (x as f32 + dx, y as f32 + dy);
        let inside = tx >= 0.0 && ty >= 0.0 && tx <= (w - 1) as f32 && ty <= (h - 1) as f32;
        let ok = inside
            && backward.is_none_or(|b| {
                let [bx, by] = sample(b, tx, ty);
                (dx + bx).powi(2) + (dy + by).powi(2) <= threshold * threshold
            });
        image::Luma([if ok { 255 } else { 0 }])
    })
}

/// Checks that `valid` holds one mask per field of `flow`, in the same order.
pub fn aligned(flow: &FlowSeq, valid: &MaskSeq) -> Result<(), OpError> {
    if valid.indices != flow.from {
        return Err(OpError::with_help(
            format!(
                "the validity masks (frames {:?}…, {} of them) do not belong to this flow ({} pairs from frames {:?}…)",
                &valid.indices[..valid.indices.len().min(3)],
                valid.indices.len(),
                flow.from.len(),
                &flow.from[..flow.from.len().min(3)]
            ),
            "wire `valid` from the same node as `flow`",
        ));
    }
    Ok(())
}

/// Bilinear sample of a flow field at pixel position (x, y) (pixel indices, clamped).
pub fn sample(f: &FlowField, x: f32, y: f32) -> [f32; 2] {
    let (w, h) = (f.width as f32, f.height as f32);
    let (x, y) = (x.clamp(0.0, w - 1.0), y.clamp(0.0, h - 1.0));
    let (x0, y0) = (x.floor(), y.floor());
    let (x1, y1) = ((x0 + 1.0).min(w - 1.0), (y0 + 1.0).min(h - 1.0));
    let (fx, fy) = (x - x0, y - y0);
    let g = |xx: f32, yy: f32| f.get(xx as u32, yy as u32);
    let (a, b, c, d) = (g(x0, y0), g(x1, y0), g(x0, y1), g(x1, y1));
    std::array::from_fn(|k| (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy)
}

/// Mean endpoint error of `est` against `truth` over the pixels where `mask` is set (all
/// pixels when `None`); `None` when no pixel counts.
pub fn endpoint_error(est: &FlowField, truth: &FlowField, mask: Option<&GrayImage>) -> Option<f64> {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for y in 0..truth.height {
        for x in 0..truth.width {
            if mask.is_some_and(|m| m.get_pixel(x, y).0[0] < 128) {
                continue;
            }
            let (e, t) = (est.get(x, y), truth.get(x, y));
            sum += f64::from(((e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2)).sqrt());
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consistency_flags_inconsistent_and_leaving_pixels() {
        let mut fwd = FlowField::zeros(6, 4);
        let mut bwd = FlowField::zeros(6, 4);
        for i in 0..24 {
            fwd.data[2 * i] = 1.0;
            bwd.data[2 * i] = -1.0;
        }
        bwd.data[2 * (2 * 6 + 3)] = 3.0; // backward at (3, 2) disagrees
        let v = consistency(&fwd, Some(&bwd), 0.5);
        assert_eq!(v.get_pixel(0, 0).0[0], 255);
        assert_eq!(v.get_pixel(5, 0).0[0], 0, "target leaves the image");
        assert_eq!(v.get_pixel(2, 2).0[0], 0, "round trip misses by 4 px");
        assert_eq!(endpoint_error(&fwd, &fwd, None), Some(0.0));
    }
}
