//! descry-operators: the built-in operators and the data types they exchange.
//!
//! Operators are grouped by family, one module each (`source`, `frames`, `io`); helpers
//! shared inside a family live in that family's module, never copied between operators.
//! Value types of the vision domain (frame sequences …) are defined in [`types`].
//! Nothing here knows about the command line.

pub mod baseline;
pub use descry_dataset as dataset;
pub use descry_vision::cv;
pub mod eval;
pub mod flow;
pub mod frames;
pub mod io;
pub mod listing;
pub use descry_nn as learn;
pub mod loss;
pub mod model;
pub mod plot;
pub mod plugin;
pub use descry_render as render;
pub mod report;
pub mod rng;
pub mod sample;
pub mod segment;
pub mod source;
pub mod train;
pub mod truth;
pub use descry_vision as types;
pub mod weights;

use std::sync::Arc;

use descry_graph::registry::{Registry, RegistryError};

/// Registers the cache codecs of the vision types and of this crate's own values (the
/// model, the loss settings, a learned operator's weights).
pub fn register_codecs(registry: &mut Registry) {
    types::codec::register_codecs(registry);
    registry.register_codec(Arc::new(model::value::ModelCodec));
    registry.register_codec(loss::contrastive::loss_codec());
    registry.register_codec(Arc::new(weights::WeightsCodec));
}

/// Registers every built-in operator, and the cache codecs of the value types, into `registry`.
pub fn register_builtins(registry: &mut Registry) -> Result<(), RegistryError> {
    register_codecs(registry);
    registry.register_typed::<source::images::SourceImages>()?;
    registry.register_typed::<source::render::SourceRender>()?;
    registry.register_typed::<source::dataset::SourceDataset>()?;
    registry.register_typed::<source::video::SourceVideo>()?;
    registry.register_typed::<frames::degrade::FramesDegrade>()?;
    registry.register_typed::<frames::mask::FramesMask>()?;
    registry.register_typed::<frames::resize::FramesResize>()?;
    registry.register_typed::<frames::select::FramesSelect>()?;
    registry.register_typed::<io::write_images::WriteImages>()?;
    registry.register_typed::<io::write_dataset::WriteDataset>()?;
    registry.register_typed::<io::write_video::WriteVideo>()?;
    registry.register_typed::<io::write_masks::WriteMasks>()?;
    registry.register_typed::<truth::matches::TruthMatches>()?;
    registry.register_typed::<truth::flow::TruthFlow>()?;
    registry.register_typed::<flow::farneback::FlowFarneback>()?;
    registry.register_typed::<flow::dis::FlowDis>()?;
    registry.register_typed::<flow::tvl1::FlowTvl1>()?;
    registry.register_typed::<flow::deepflow::FlowDeepFlow>()?;
    registry.register_typed::<flow::flownet::FlowFlowNet>()?;
    registry.register_typed::<flow::compose::FlowCompose>()?;
    registry.register_typed::<train::flownet::TrainFlowNet>()?;
    registry.register_typed::<segment::truth::SegmentTruth>()?;
    registry.register_typed::<segment::motion::SegmentMotion>()?;
    registry.register_typed::<segment::onnx::SegmentOnnx>()?;
    registry.register_typed::<segment::deeplab::SegmentDeeplab>()?;
    registry.register_typed::<train::deeplab::TrainDeeplab>()?;
    registry.register_typed::<sample::pairs::SamplePairs>()?;
    registry.register_typed::<model::fcn::ModelFcn>()?;
    registry.register_typed::<loss::contrastive::LossContrastive>()?;
    registry.register_typed::<train::fit::Train>()?;
    registry.register_typed::<model::describe::ModelDescribe>()?;
    registry.register_typed::<model::ensemble::ModelEnsemble>()?;
    registry.register_typed::<io::write_descriptors::WriteDescriptors>()?;
    registry.register_typed::<eval::correspondence::EvalCorrespondence>()?;
    registry.register_typed::<eval::flow::EvalFlow>()?;
    registry.register_typed::<baseline::dense_sift::DenseSift>()?;
    registry.register_typed::<baseline::sift_keypoints::SiftKeypoints>()?;
    registry.register_typed::<baseline::sift_match::SiftMatch>()?;
    registry.register_typed::<eval::track::EvalTrack>()?;
    registry.register_typed::<report::paper::ReportPaper>()?;
    Ok(())
}

/// A registry holding exactly the built-in operators.
pub fn builtin_registry() -> Registry {
    let mut registry = Registry::new();
    register_builtins(&mut registry).expect("built-in operator names are unique and well-formed");
    registry
}

#[cfg(test)]
mod tests {
    use descry_graph::params::OpParams;

    #[test]
    fn every_builtin_is_documented() {
        let registry = super::builtin_registry();
        assert!(registry.len() >= 4);
        for op in registry.iter() {
            let spec = op.spec();
            assert!(!spec.doc.trim().is_empty(), "{} has no doc", spec.name);
            for port in spec.inputs.iter().chain(&spec.outputs) {
                assert!(!port.doc.trim().is_empty(), "{}.{} has no doc", spec.name, port.name);
            }
            for p in &spec.params {
                assert!(!p.doc.trim().is_empty(), "{} param {} has no doc", spec.name, p.name);
            }
        }
        assert!(<() as OpParams>::docs().is_empty());
    }
}

/// Helpers for the operators' unit tests.
#[cfg(test)]
pub(crate) mod testing;
