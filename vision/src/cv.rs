//! The bridge to OpenCV (Debian's 4.6 through the `opencv` crate): conversions between
//! `image` buffers and `Mat`s that borrow them (no copies; RGB order kept explicit), and
//! OpenCV errors as operator errors.

use descry_graph::OpError;
use image::{GrayImage, RgbImage};
use opencv::core::{Mat, Vec2f, Vec3b};
use opencv::prelude::*;

use crate::FlowField;

/// An OpenCV error as a node failure, with what was being done.
pub fn cv_error(what: &str, e: opencv::Error) -> OpError {
    OpError::failed(format!("OpenCV failed to {what}: {}", e.message))
}

/// Greyscale of an RGB frame, computed by OpenCV (`COLOR_RGB2GRAY`) straight from the
/// frame's buffer into the returned image's buffer.
pub fn gray(img: &RgbImage) -> Result<GrayImage, OpError> {
    let (w, h) = img.dimensions();
    let src = Mat::new_rows_cols_with_bytes::<Vec3b>(h as i32, w as i32, img.as_raw())
        .map_err(|e| cv_error("wrap a frame", e))?;
    let mut out = GrayImage::new(w, h);
    {
        let mut dst = Mat::new_rows_cols_with_bytes_mut::<u8>(h as i32, w as i32, &mut out)
            .map_err(|e| cv_error("wrap a buffer", e))?;
        opencv::imgproc::cvt_color_def(&src, &mut dst, opencv::imgproc::COLOR_RGB2GRAY)
            .map_err(|e| cv_error("convert to grey", e))?;
    }
    Ok(out)
}

/// A `Mat` borrowing an image's buffer (no copy).
pub type MatRef<'a> = opencv::boxed_ref::BoxedRef<'a, Mat>;

/// A `Mat` (CV_8UC1) borrowing a grey image.
pub fn gray_mat(img: &GrayImage) -> Result<MatRef<'_>, OpError> {
    Mat::new_rows_cols_with_bytes::<u8>(img.height() as i32, img.width() as i32, img.as_raw())
        .map_err(|e| cv_error("wrap a grey image", e))
}

/// Copies a CV_32FC2 flow `Mat` into a [`FlowField`].
pub fn flow_from_mat(m: &Mat) -> Result<FlowField, OpError> {
    let (w, h) = (m.cols() as u32, m.rows() as u32);
    let data: &[Vec2f] = m.data_typed().map_err(|e| cv_error("read a flow field", e))?;
    Ok(FlowField { width: w, height: h, data: data.iter().flat_map(|v| [v[0], v[1]]).collect() })
}

/// A BGR `Mat` (as OpenCV decodes video) as an RGB image.
pub fn rgb_from_bgr(m: &Mat) -> Result<RgbImage, OpError> {
    let (w, h) = (m.cols() as u32, m.rows() as u32);
    let mut out = RgbImage::new(w, h);
    {
        let mut dst = Mat::new_rows_cols_with_bytes_mut::<Vec3b>(h as i32, w as i32, &mut out)
            .map_err(|e| cv_error("wrap a buffer", e))?;
        opencv::imgproc::cvt_color_def(m, &mut dst, opencv::imgproc::COLOR_BGR2RGB)
            .map_err(|e| cv_error("convert BGR to RGB", e))?;
    }
    Ok(out)
}

/// An RGB image as a new BGR `Mat` (for OpenCV writers).
pub fn bgr_from_rgb(img: &RgbImage) -> Result<Mat, OpError> {
    let (w, h) = img.dimensions();
    let src = Mat::new_rows_cols_with_bytes::<Vec3b>(h as i32, w as i32, img.as_raw())
        .map_err(|e| cv_error("wrap a frame", e))?;
    let mut out = Mat::default();
    opencv::imgproc::cvt_color_def(&src, &mut out, opencv::imgproc::COLOR_RGB2BGR)
        .map_err(|e| cv_error("convert RGB to BGR", e))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_and_colour_order_round_trip() {
        let img = RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 40, y as u8 * 80, 200]));
        let g = gray(&img).unwrap();
        let expect = (0.299 * 160.0 + 0.587 * 0.0 + 0.114 * 200.0f32).round() as u8;
        assert!((i32::from(g.get_pixel(4, 0).0[0]) - i32::from(expect)).abs() <= 1);
        let bgr = bgr_from_rgb(&img).unwrap();
        let px: &Vec3b = bgr.at_2d(1, 2).unwrap();
        assert_eq!(px.0, [200, 80, 80]);
        assert_eq!(rgb_from_bgr(&bgr).unwrap(), img);
    }
}
