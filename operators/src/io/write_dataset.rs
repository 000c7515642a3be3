//! `io.write_dataset`: frames and ground truth written as a dataset folder (format v1).

use std::path::PathBuf;

use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::dataset::{DatasetMeta, DatasetWriter, Layer, FORMAT_VERSION};
use crate::types::{CoordSeq, FlowSeq, FrameSeq, MaskSeq};

op_params! {
    /// Params of `io.write_dataset`.
    pub struct WriteDatasetParams {
        /// Output folder; the node's folder in the run directory when absent (relative to the graph file).
        dir: Option<PathBuf> = None,
        /// With `dir`: write into it even when it already holds files (otherwise refused).
        overwrite: bool = false,
    }
}

/// Writes a dataset folder that `source.dataset` reads back.
pub struct WriteDataset;

impl TypedOperator for WriteDataset {
    type Params = WriteDatasetParams;
    const NAME: &'static str = "io.write_dataset";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Writes frames and whichever ground-truth layers are wired (masks, coords, flow, \
        valid) as a dataset folder in format v1; every file is written atomically and meta.yaml last.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the frames (their splits and provenance go into meta.yaml)"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks"),
            PortSpec::optional("coords", CoordSeq::TYPE, "object-coordinate maps"),
            PortSpec::optional("flow", FlowSeq::TYPE, "forward flow between consecutive frames"),
            PortSpec::optional("valid", MaskSeq::TYPE, "validity of that flow"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the dataset's meta.yaml")]
    }

    fn run(p: &WriteDatasetParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let masks = inputs.optional::<MaskSeq>("masks")?;
        let coords = inputs.optional::<CoordSeq>("coords")?;
        let flow = inputs.optional::<FlowSeq>("flow")?;
        let valid = inputs.optional::<MaskSeq>("valid")?;
        let n = frames.len();
        for (name, len) in [("masks", masks.map(|m| m.masks.len())), ("coords", coords.map(|c| c.maps.len()))] {
            if let Some(len) = len.filter(|&l| l != n) {
                return Err(OpError::failed(format!("{len} {name} for {n} frames: every frame needs one")));
            }
        }
        for (name, len) in [("flow", flow.map(|f| f.fields.len())), ("valid", valid.map(|v| v.masks.len()))] {
            if let Some(len) = len.filter(|&l| l + 1 != n) {
                return Err(OpError::failed(format!(
                    "{len} {name} fields for {n} frames: a dataset needs one per consecutive pair"
                )));
            }
        }
        let dir = super::output_dir(&p.dir, p.overwrite, ctx)?;
        let err = |e: crate::dataset::DatasetError| OpError::failed(e.to_string());
        let writer = DatasetWriter::create(&dir).map_err(err)?;
        if p.dir.is_some() && p.overwrite {
            writer.clear().map_err(err)?;
        }
        let positions: Vec<usize> = (0..n).collect();
        ctx.map_items(&positions, "writing dataset", |_, &i| {
            writer.frame(i, &frames.frames[i].image).map_err(err)?;
            if let Some(m) = masks {
                writer.mask(Layer::Masks, i, &m.masks[i]).map_err(err)?;
            }
            if let Some(c) = coords {
                writer.coords(i, &c.maps[i]).map_err(err)?;
            }
            if i + 1 < n {
                if let Some(f) = flow {
                    writer.flow(i, &f.fields[i]).map_err(err)?;
                }
                if let Some(v) = valid {
                    writer.mask(Layer::Valid, i, &v.masks[i]).map_err(err)?;
                }
            }
            Ok(())
        })?;
        let mut layers = Vec::new();
        for (present, layer) in [
            (masks.is_some(), Layer::Masks),
            (coords.is_some(), Layer::Coords),
            (flow.is_some(), Layer::Flow),
            (valid.is_some(), Layer::Valid),
        ] {
            if present {
                layers.push(layer);
            }
        }
        let (w, h) = frames.size();
        let split = if frames.frames.iter().all(|f| f.split.is_some()) {
            frames.frames.iter().filter_map(|f| f.split).collect()
        } else {
            Vec::new()
        };
        let meta = DatasetMeta {
            format: FORMAT_VERSION,
            name: frames.info.name.clone(),
            fps: frames.fps,
            size: [w, h],
            frames: n,
            object: frames.info.object.clone(),
            background: frames.info.background.clone(),
            split,
            layers,
            camera: frames.info.camera,
            generator: Some(format!("descry {} io.write_dataset", env!("CARGO_PKG_VERSION"))),
        };
        writer.finish(&meta).map_err(err)?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths: vec![dir.join("meta.yaml")] })))
    }
}
