#!/usr/bin/env bash
# Builds descry with the `cuda` feature (burn's CUDA backend) against Debian's LLVM 22, laid
# out by scripts/setup.sh --cuda; extra arguments go to cargo. No CUDA toolkit is needed:
# the driver and NVRTC are loaded at run time.
#   scripts/build-cuda.sh                      # cargo build --release --features cuda
#   scripts/build-cuda.sh --target-dir /tmp/t  # any cargo build option
set -euo pipefail
cd "$(dirname "$0")/.."
root="${DESCRY_TOOLS:-$HOME/.cache/descry/tools}/llvm"
if ! ls "$root"/tracel/tracel-llvm-*/.tracel-llvm-installed >/dev/null 2>&1; then
  echo "build-cuda: error: no LLVM laid out under $root; run scripts/setup.sh --cuda first" >&2
  exit 1
fi
XDG_DATA_HOME="$root" exec cargo build --release --locked --features cuda "$@"
