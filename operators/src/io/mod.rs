//! Writers: operators that put results on disk.

pub mod write_dataset;
pub mod write_descriptors;
pub mod write_images;
pub mod write_masks;
pub mod write_video;

use std::path::Path;

use descry_graph::rundir::write_atomic;
use descry_graph::OpError;

/// Encodes `img` in `format` and writes it to `path` atomically.
pub fn write_image<P, C>(path: &Path, img: &image::ImageBuffer<P, C>, format: image::ImageFormat) -> Result<(), OpError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), format)
        .map_err(|e| OpError::failed(format!("cannot encode `{}`: {e}", path.display())))?;
    write_atomic(path, &bytes).map_err(|e| OpError::io("write", path, e))
}
