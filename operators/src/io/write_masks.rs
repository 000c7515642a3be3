//! `io.write_masks`: masks written as 8-bit PNG files, atomically and in parallel.

use std::path::PathBuf;

use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::types::MaskSeq;

op_params! {
    /// Params of `io.write_masks`.
    pub struct WriteMasksParams {
        /// Output folder; the node's folder in the run directory when absent (relative to the graph file).
        dir: Option<PathBuf> = None,
        /// With `dir`: write into it even when it already holds files (otherwise refused).
        overwrite: bool = false,
        /// File-name prefix; files are named `<prefix><frame index, 6 digits>.png`.
        prefix: String = String::new(),
    }
}

/// Writes masks as PNG files.
pub struct WriteMasks;

impl TypedOperator for WriteMasks {
    type Params = WriteMasksParams;
    const NAME: &'static str = "io.write_masks";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Writes every mask (object or validity masks) as an 8-bit PNG named by its frame index, \
        each file atomically, in parallel.";

    fn check(p: &Self::Params) -> Vec<descry_graph::ParamIssue> {
        super::check_prefix(&p.prefix)
    }

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("masks", MaskSeq::TYPE, "the masks to write")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "paths of the written files, in order")]
    }

    fn run(p: &WriteMasksParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let masks = inputs.get::<MaskSeq>("masks")?;
        let dir = super::output_dir(&p.dir, p.overwrite, ctx)?;
        let items: Vec<(usize, &std::sync::Arc<image::GrayImage>)> =
            masks.indices.iter().copied().zip(&masks.masks).collect();
        let paths = ctx.map_items(&items, "writing", |_, (index, mask)| {
            let path = dir.join(format!("{}{index:06}.png", p.prefix));
            super::write_image(&path, mask.as_ref(), image::ImageFormat::Png)?;
            Ok(path)
        })?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths })))
    }
}
