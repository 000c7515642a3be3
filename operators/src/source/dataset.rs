//! `source.dataset`: a dataset folder (format v1) read back as frames and ground truth.

use std::path::PathBuf;
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, DatasetError, Layer};
use crate::types::{CoordSeq, FlowSeq, Frame, FrameSeq, MaskSeq, SeqInfo, Split};

/// Which frames to read by split.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitFilter {
    /// Every frame.
    #[default]
    All,
    /// Frames of the train split only.
    Train,
    /// Frames of the test split only.
    Test,
}

op_params! {
    /// Params of `source.dataset`.
    pub struct DatasetParams {
        /// The dataset folder (with meta.yaml); relative to the graph file.
        dir: PathBuf,
        /// Which frames to read: all, train or test.
        split: SplitFilter = SplitFilter::All,
        /// First frame (dataset index) to read.
        start: usize = 0,
        /// One past the last frame to read; all when absent.
        end: Option<usize> = None,
        /// Read every `step`-th frame (flow needs step 1: its files hold consecutive pairs).
        step: usize = 1,
    }
}

/// Reads a dataset folder written by `descry render` or any other tool.
pub struct SourceDataset;

fn dataset_error(e: DatasetError) -> OpError {
    let help = match &e {
        DatasetError::MissingLayer { .. } => "render the dataset with that layer, or unwire the output that needs it",
        DatasetError::Meta { .. } => "fix meta.yaml; docs/dataset-format.md lists its fields",
        _ => "docs/dataset-format.md describes every file of a dataset",
    };
    OpError::with_help(e.to_string(), help)
}

impl TypedOperator for SourceDataset {
    type Params = DatasetParams;
    const NAME: &'static str = "source.dataset";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Reads a dataset folder in descry's format v1 (frames/, masks/, coords/, flow/, valid/ \
        and meta.yaml) as frames plus whichever ground-truth layers the graph uses. A layer the graph needs but \
        the dataset lacks is an error naming both; every file is checked (size, dtype, magic number) on read.";

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the frames, with their splits"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks (layer `masks`)"),
            PortSpec::optional("coords", CoordSeq::TYPE, "object-coordinate maps (layer `coords`)"),
            PortSpec::optional("flow", FlowSeq::TYPE, "forward flow between consecutive frames (layer `flow`)"),
            PortSpec::optional("valid", MaskSeq::TYPE, "validity of that flow (layer `valid`)"),
        ]
    }

    fn input_paths(p: &DatasetParams) -> Vec<(&'static str, std::path::PathBuf)> {
        vec![("dir", p.dir.clone())]
    }

    fn check(p: &DatasetParams) -> Vec<ParamIssue> {
        crate::frames::range_issues(p.start, p.end, p.step)
    }

    fn run(p: &DatasetParams, _inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let ds = Dataset::open(&ctx.resolve_path(&p.dir)).map_err(dataset_error)?;
        let meta = &ds.meta;
        let wanted = |name: &str, layer: Layer| -> Result<bool, OpError> {
            if !ctx.output_wanted(name) {
                return Ok(false);
            }
            let by = format!("node `{}` needs for its output `{name}`", ctx.node_id);
            ds.require(&[layer], &by).map_err(dataset_error)?;
            Ok(true)
        };
        let (want_masks, want_coords) = (wanted("masks", Layer::Masks)?, wanted("coords", Layer::Coords)?);
        let (want_flow, want_valid) = (wanted("flow", Layer::Flow)?, wanted("valid", Layer::Valid)?);
        let split_of = |i: usize| meta.split.get(i).copied();
        let end = p.end.unwrap_or(meta.frames).min(meta.frames);
        let chosen: Vec<usize> = (p.start..end)
            .step_by(p.step)
            .filter(|&i| match p.split {
                SplitFilter::All => true,
                SplitFilter::Train => split_of(i) == Some(Split::Train),
                SplitFilter::Test => split_of(i) == Some(Split::Test),
            })
            .collect();
        if chosen.is_empty() {
            return Err(OpError::with_help(
                format!("no frames of `{}` match split {:?}, start {}, end {end}", ds.dir.display(), p.split, p.start),
                "check `split` (the dataset's meta.yaml lists each frame's split), `start` and `end`",
            ));
        }
        let frames = ctx.map_items(&chosen, "reading frames", |_, &i| {
            Ok(Frame { index: i, image: Arc::new(ds.frame(i).map_err(dataset_error)?), split: split_of(i) })
        })?;
        let info = SeqInfo {
            name: meta.name.clone(),
            object: meta.object.clone(),
            background: meta.background.clone(),
            camera: meta.camera,
        };
        let mut out = Outputs::new().with("frames", Value::new(FrameSeq { frames, fps: meta.fps, info }));
        if want_masks {
            let masks = ctx.map_items(&chosen, "reading masks", |_, &i| {
                Ok(Arc::new(ds.mask(Layer::Masks, i).map_err(dataset_error)?))
            })?;
            out.set("masks", Value::new(MaskSeq { indices: chosen.clone(), masks }));
        }
        if want_coords {
            let maps =
                ctx.map_items(&chosen, "reading coords", |_, &i| Ok(Arc::new(ds.coords(i).map_err(dataset_error)?)))?;
            out.set(
                "coords",
                Value::new(CoordSeq {
                    splits: chosen.iter().map(|&i| split_of(i)).collect(),
                    indices: chosen.clone(),
                    maps,
                }),
            );
        }
        // Flow files hold consecutive pairs: keep the pairs whose both frames were chosen.
        let pairs: Vec<usize> = chosen.windows(2).filter(|w| w[1] == w[0] + 1).map(|w| w[0]).collect();
        if (want_flow || want_valid) && pairs.is_empty() {
            return Err(OpError::with_help(
                "the selection has no two consecutive frames, so no flow pair",
                "use `step: 1` and a range or split of at least two frames",
            ));
        }
        if want_flow {
            let fields =
                ctx.map_items(&pairs, "reading flow", |_, &i| Ok(Arc::new(ds.flow(i).map_err(dataset_error)?)))?;
            out.set(
                "flow",
                Value::new(FlowSeq { from: pairs.clone(), to: pairs.iter().map(|i| i + 1).collect(), fields }),
            );
        }
        if want_valid {
            let masks = ctx.map_items(&pairs, "reading validity", |_, &i| {
                Ok(Arc::new(ds.mask(Layer::Valid, i).map_err(dataset_error)?))
            })?;
            out.set("valid", Value::new(MaskSeq { indices: pairs, masks }));
        }
        Ok(out)
    }
}
