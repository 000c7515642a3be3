//! The `weights` value: a learned operator's trained network as SafeTensors bytes with the
//! network's name, passed from a training node (`train.flownet`, `train.deeplab`) to the
//! operator that applies it (`flow.flownet`, `segment.deeplab`) — so one graph trains and
//! uses a network, and the node cache keeps the training — and how such an operator loads
//! its network from those wired weights or from a checkpoint file named by a param.

use std::path::Path;
use std::sync::Arc;

use burn::module::Module;
use descry_graph::value::{PortValue, TypedValue, ValueType};
use descry_graph::OpError;

use crate::learn::checkpoint;

/// A trained network's weights.
#[derive(Clone, Debug)]
pub struct NetWeights {
    /// Which network they are for (`flownet`, `deeplab`).
    pub network: String,
    /// The SafeTensors bytes (the same as the checkpoint file the training node writes).
    pub bytes: Arc<Vec<u8>>,
}

impl PortValue for NetWeights {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        format!("{} weights, {:.1} MiB", self.network, self.bytes.len() as f64 / (1024.0 * 1024.0))
    }
}

impl TypedValue for NetWeights {
    const TYPE: ValueType =
        ValueType { name: "weights", doc: "a learned operator's trained network weights (SafeTensors) and its name" };
}

impl NetWeights {
    /// The optional `weights` input of an operator whose network node `trainer` trains.
    pub fn input(trainer: &str) -> descry_graph::PortSpec {
        descry_graph::PortSpec::optional(
            "weights",
            NetWeights::TYPE,
            &format!("the trained network from a `{trainer}` node (instead of the `weights` param)"),
        )
    }

    /// The weights of `net`, named `network`.
    pub fn of<M: Module>(net: &M, network: &str) -> Result<NetWeights, OpError> {
        let bytes = checkpoint::module_bytes(net).map_err(OpError::failed)?;
        Ok(NetWeights { network: network.to_string(), bytes: Arc::new(bytes) })
    }
}

/// Where a learned operator gets its network.
pub struct WeightsSource<'a> {
    /// The value on the operator's `weights` input, when wired.
    pub wired: Option<&'a NetWeights>,
    /// The checkpoint file of its `weights` param (resolved), when given.
    pub file: Option<&'a Path>,
    /// The network the operator needs (`flownet`, `deeplab`).
    pub network: &'a str,
    /// The node that trains it, for messages (`train.flownet`).
    pub trainer: &'a str,
    /// The network in words, for messages ("the FlowNet flow network").
    pub what: &'a str,
}

impl WeightsSource<'_> {
    /// Loads the weights into `net`: exactly one source, for the right network, fitting it.
    pub fn load_into<M: Module>(&self, net: &mut M) -> Result<(), OpError> {
        let help_trained = format!(
            "wire a `{}` node's `weights` output to the `weights` input, or name the checkpoint it wrote in the `weights` param",
            self.trainer
        );
        match (self.wired, self.file) {
            (Some(_), Some(file)) => Err(OpError::with_help(
                format!("both the `weights` input and the `weights` param (`{}`) are given", file.display()),
                "keep one: the wired weights or the checkpoint file",
            )),
            (None, None) => Err(OpError::with_help(format!("no weights for {}", self.what), help_trained)),
            (Some(w), None) if w.network != self.network => Err(OpError::with_help(
                format!("the wired weights are of the {} network; this operator needs {}", w.network, self.what),
                format!("wire the `weights` output of a `{}` node", self.trainer),
            )),
            (Some(w), None) => {
                checkpoint::load_module_bytes(net, w.bytes.as_ref().clone(), "the wired weights", self.what)
                    .map_err(OpError::failed)
            }
            (None, Some(file)) => checkpoint::load_module(net, file, self.what)
                .map_err(|e| OpError::with_help(e, format!("give the checkpoint a `{}` node wrote", self.trainer))),
        }
    }
}

/// Cache codec of [`NetWeights`].
pub struct WeightsCodec;

impl descry_graph::cache::ValueCodec for WeightsCodec {
    fn value_type(&self) -> ValueType {
        NetWeights::TYPE
    }

    fn version(&self) -> u32 {
        1
    }

    fn encode(
        &self,
        value: &descry_graph::Value,
        out: &mut descry_graph::cache::ByteWriter,
    ) -> Result<(), descry_graph::cache::CodecError> {
        let w = value.get::<NetWeights>().ok_or_else(|| descry_graph::cache::CodecError("not weights".into()))?;
        out.str(&w.network);
        out.bytes(&w.bytes);
        Ok(())
    }

    fn decode(
        &self,
        input: &mut descry_graph::cache::ByteReader<'_>,
    ) -> Result<descry_graph::Value, descry_graph::cache::CodecError> {
        let network = input.str()?;
        let bytes = Arc::new(input.bytes()?.into_owned());
        Ok(descry_graph::Value::new(NetWeights { network, bytes }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::flownet::FlowNet;
    use burn::prelude::*;
    use descry_graph::cache::{ByteReader, ByteWriter, ValueCodec};

    #[test]
    fn wired_weights_load_and_wrong_sources_are_refused() {
        let device = Device::flex();
        let trained = FlowNet::seeded(&device, 9);
        let w = NetWeights::of(&trained, "flownet").unwrap();
        let source = |wired, file| WeightsSource {
            wired,
            file,
            network: "flownet",
            trainer: "train.flownet",
            what: "the FlowNet flow network",
        };
        let mut net = FlowNet::new(&device);
        source(Some(&w), None).load_into(&mut net).unwrap();
        assert_eq!(checkpoint::module_bytes(&net).unwrap(), *w.bytes, "the wired weights were loaded");

        let err = |r: Result<(), OpError>| r.unwrap_err().to_string();
        assert!(err(source(None, None).load_into(&mut net)).contains("no weights for the FlowNet"));
        let file = Path::new("x.safetensors");
        assert!(err(source(Some(&w), Some(file)).load_into(&mut net)).contains("both the `weights` input"));
        let other = NetWeights { network: "deeplab".into(), bytes: w.bytes.clone() };
        assert!(err(source(Some(&other), None).load_into(&mut net)).contains("are of the deeplab network"));
        let garbage = NetWeights { network: "flownet".into(), bytes: Arc::new(b"junk".to_vec()) };
        assert!(err(source(Some(&garbage), None).load_into(&mut net)).contains("cannot read the wired weights"));

        let mut bytes = ByteWriter::new();
        WeightsCodec.encode(&descry_graph::Value::new(w.clone()), &mut bytes).unwrap();
        let bytes = bytes.into_bytes();
        let back = WeightsCodec.decode(&mut ByteReader::new(&bytes)).unwrap();
        let back = back.get::<NetWeights>().unwrap();
        assert_eq!((back.network.as_str(), back.bytes.len()), ("flownet", w.bytes.len()));
        assert!(WeightsCodec.decode(&mut ByteReader::new(&bytes[..bytes.len() - 1])).is_err());
    }
}
