//! Which burn backend the differentiable part runs on: `flex` (pure Rust, always built) or
//! `tch` (libtorch, behind the `tch` cargo feature: build with
//! `LIBTORCH_USE_PYTORCH=1 cargo build --release --features tch` next to a `torch` 2.9 wheel,
//! and run with its `torch/lib` on `LD_LIBRARY_PATH`).

use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// A compute backend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn's pure-Rust CPU backend.
    #[default]
    Flex,
    /// libtorch on the CPU (cargo feature `tch`).
    Tch,
}

impl Backend {
    /// The name used in graphs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Tch => "tch",
        }
    }

    /// The backends this build has.
    pub fn available() -> Vec<Backend> {
        let mut v = vec![Backend::Flex];
        if cfg!(feature = "tch") {
            v.push(Backend::Tch);
        }
        v
    }

    /// The inference device of this backend, or why this build cannot give it.
    pub fn device(self) -> Result<Device, String> {
        match self {
            Backend::Flex => Ok(Device::flex()),
            // burn 0.22 marks burn-tch deprecated (to be replaced by its CubeCL CPU backend,
            // whose build downloads LLVM); it is still the way to PyTorch's CPU kernels.
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::Tch => Ok(Device::libtorch()),
            #[cfg(not(feature = "tch"))]
            Backend::Tch => Err("this descry was built without the `tch` feature; rebuild with \
                 `LIBTORCH_USE_PYTORCH=1 cargo build --release --features tch` (needs the torch 2.9 wheel), \
                 or use backend `flex`"
                .into()),
        }
    }

    /// Parses a name (`flex`, `tch`).
    pub fn parse(s: &str) -> Result<Backend, String> {
        match s {
            "flex" => Ok(Backend::Flex),
            "tch" => Ok(Backend::Tch),
            _ => Err(format!("unknown backend `{s}` (flex, tch)")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flex_is_always_there_and_names_parse() {
        assert!(Backend::available().contains(&Backend::Flex));
        assert_eq!(Backend::Flex.device().unwrap(), Device::flex());
        assert_eq!(Backend::parse("tch"), Ok(Backend::Tch));
        assert!(Backend::parse("cuda").unwrap_err().contains("unknown backend"));
        if !cfg!(feature = "tch") {
            assert!(Backend::Tch.device().unwrap_err().contains("without the `tch` feature"));
        }
    }
}
