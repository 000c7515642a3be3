//! `io.write_images`: a frame sequence written as image files, atomically and in parallel.

use std::path::PathBuf;

use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value,
};
use serde::{Deserialize, Serialize};

use crate::types::FrameSeq;

/// Image file format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageFormat {
    /// Lossless PNG.
    #[default]
    Png,
    /// JPEG (quality 95).
    Jpg,
}

op_params! {
    /// Params of `io.write_images`.
    pub struct WriteImagesParams {
        /// Output folder; the node's folder in the run directory when absent. Relative paths
        /// are relative to the graph file.
        dir: Option<PathBuf> = None,
        /// With `dir`: write into it even when it already holds files (otherwise refused).
        overwrite: bool = false,
        /// File-name prefix; files are named `<prefix><source index, 6 digits>.<ext>`.
        prefix: String = String::new(),
        /// File format: png or jpg.
        format: ImageFormat = ImageFormat::Png,
    }
}

/// Writes frames as numbered image files.
pub struct WriteImages;

impl TypedOperator for WriteImages {
    type Params = WriteImagesParams;
    const NAME: &'static str = "io.write_images";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Writes every frame as an image file named by its source index \
        (each file written atomically: temp file + rename), frames encoded in parallel.";

    fn check(p: &Self::Params) -> Vec<descry_graph::ParamIssue> {
        super::check_prefix(&p.prefix)
    }

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the frames to write")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "paths of the written files, in frame order")]
    }

    fn run(p: &WriteImagesParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<FrameSeq>("frames")?;
        let dir = super::output_dir(&p.dir, p.overwrite, ctx)?;
        std::fs::create_dir_all(&dir).map_err(|e| OpError::io("create", &dir, e))?;
        let (ext, format) = match p.format {
            ImageFormat::Png => ("png", image::ImageFormat::Png),
            ImageFormat::Jpg => ("jpg", image::ImageFormat::Jpeg),
        };
        let paths = ctx.map_items(&seq.frames, "writing", |_, frame| {
            let path = dir.join(format!("{}{:06}.{ext}", p.prefix, frame.index));
            super::write_image(&path, frame.image.as_ref(), format)?;
            Ok(path)
        })?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{run_op, synthetic_frames};

    #[test]
    fn writes_lossless_pngs_named_by_index() {
        let out_dir = tempfile::tempdir().unwrap();
        let seq = synthetic_frames(3, 8, 6, None);
        let p = WriteImagesParams { dir: Some(out_dir.path().into()), prefix: "f".into(), ..Default::default() };
        let out = run_op::<WriteImages>(&p, vec![Some(Value::new(seq.clone()))]).unwrap();
        let files = out.get::<FileList>().unwrap();
        assert_eq!(files.paths[2].file_name().unwrap(), "f000002.png");
        let back = image::open(&files.paths[1]).unwrap().to_rgb8();
        assert_eq!(&back, seq.frames[1].image.as_ref());
    }
}
