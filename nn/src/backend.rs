//! Which burn backend the differentiable part runs on: `flex` (pure Rust, always built),
//! `tch` (libtorch, behind the `tch` cargo feature: build with
//! `LIBTORCH_USE_PYTORCH=1 cargo build --release --features tch` next to a `torch` 2.9 wheel,
//! and run with its `torch/lib` on `LD_LIBRARY_PATH`), or `cuda` (burn's cubecl CUDA backend,
//! behind the `cuda` feature: `cargo build --release --features cuda` needs no CUDA toolkit;
//! the driver and NVRTC are loaded when a CUDA device is first used).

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
    /// libtorch on the first CUDA GPU (cargo feature `tch`, built against the CUDA build of
    /// PyTorch's libtorch).
    #[serde(rename = "tch-cuda")]
    TchCuda,
    /// burn's CUDA backend (cubecl) on the first GPU (cargo feature `cuda`).
    Cuda,
}

impl Backend {
    /// The name used in graphs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Tch => "tch",
            Backend::TchCuda => "tch-cuda",
            Backend::Cuda => "cuda",
        }
    }

    /// The backends this build has (`tch-cuda` is left out: whether libtorch has CUDA shows
    /// only when it is asked for a GPU).
    pub fn available() -> Vec<Backend> {
        let mut v = vec![Backend::Flex];
        if cfg!(feature = "tch") {
            v.push(Backend::Tch);
        }
        if cfg!(feature = "cuda") {
            v.push(Backend::Cuda);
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
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::TchCuda => Ok(Device::libtorch_cuda(0)),
            #[cfg(not(feature = "tch"))]
            Backend::TchCuda => Err("this descry was built without the `tch` feature; rebuild with \
                 `LIBTORCH_USE_PYTORCH=1 cargo build --release --features tch` next to the CUDA build of torch, \
                 or use backend `flex`"
                .into()),
            #[cfg(feature = "cuda")]
            Backend::Cuda => cuda_device(),
            #[cfg(not(feature = "cuda"))]
            Backend::Cuda => Err("this descry was built without the `cuda` feature; rebuild with \
                 `cargo build --release --features cuda` (no CUDA toolkit needed; the NVIDIA driver and the \
                 `nvidia-*-cu12` wheels' libraries at run time), or use backend `flex`"
                .into()),
        }
    }

    /// Parses a name (`flex`, `tch`, `tch-cuda`, `cuda`).
    pub fn parse(s: &str) -> Result<Backend, String> {
        match s {
            "flex" => Ok(Backend::Flex),
            "tch" => Ok(Backend::Tch),
            "tch-cuda" => Ok(Backend::TchCuda),
            "cuda" => Ok(Backend::Cuda),
            _ => Err(format!("unknown backend `{s}` (flex, tch, tch-cuda, cuda)")),
        }
    }
}

/// The first CUDA GPU, once the driver library is found, starts and sees a device: cubecl
/// would otherwise panic on the first tensor of a machine without one.
#[cfg(feature = "cuda")]
fn cuda_device() -> Result<Device, String> {
    use cudarc::driver::{result, sys};
    const OR_FLEX: &str = "run on a machine with an NVIDIA GPU and its driver, or use backend `flex`";
    // SAFETY: only tries to open the driver library by its usual names.
    if !unsafe { sys::is_culib_present() } {
        return Err(format!("backend `cuda`: no NVIDIA driver library (libcuda.so) could be loaded; {OR_FLEX}"));
    }
    result::init().map_err(|e| format!("backend `cuda`: the NVIDIA driver did not start ({e}); {OR_FLEX}"))?;
    match result::device::get_count() {
        Ok(n) if n > 0 => Ok(Device::cuda(0)),
        Ok(_) => Err(format!("backend `cuda`: the NVIDIA driver sees no GPU; {OR_FLEX}")),
        Err(e) => Err(format!("backend `cuda`: the NVIDIA driver cannot count its GPUs ({e}); {OR_FLEX}")),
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
        assert_eq!(Backend::parse("cuda"), Ok(Backend::Cuda));
        assert_eq!(Backend::parse("tch-cuda"), Ok(Backend::TchCuda));
        assert_eq!(serde_json::to_string(&Backend::TchCuda).unwrap(), "\"tch-cuda\"");
        assert!(Backend::parse("metal").unwrap_err().contains("unknown backend"));
        if !cfg!(feature = "tch") {
            assert!(Backend::Tch.device().unwrap_err().contains("without the `tch` feature"));
        }
        if !cfg!(feature = "cuda") {
            assert!(Backend::Cuda.device().unwrap_err().contains("without the `cuda` feature"));
        }
    }
}
