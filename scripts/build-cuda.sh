#!/usr/bin/env bash
# Builds descry with the `cuda` feature (burn's CUDA backend) against Debian's LLVM 22, laid
# out by scripts/setup.sh --cuda; extra arguments go to cargo. No CUDA toolkit is needed:
# the driver and NVRTC are loaded at run time.
#   scripts/build-cuda.sh                      # cargo build --release --features cuda
#   scripts/build-cuda.sh --target-dir /tmp/t  # any cargo build option
#   scripts/build-cuda.sh --for-tests          # the build tests/cuda_build.rs checks (below)
# --for-tests is the one definition of that build, shared by CI's prebuild (.ci/run) and the
# test: the `descry` binary only, in its own folder <cargo target dir>/tmp/cuda-build (the
# feature changes burn's crates, so little would be shared with the main build). It prints
# the binary's path as the last line of its standard output.
set -euo pipefail
cd "$(dirname "$0")/.."
root="${DESCRY_TOOLS:-$HOME/.cache/descry/tools}/llvm"
if ! ls "$root"/tracel/tracel-llvm-*/.tracel-llvm-installed >/dev/null 2>&1; then
  echo "build-cuda: error: no LLVM laid out under $root; run scripts/setup.sh --cuda first" >&2
  exit 1
fi
export XDG_DATA_HOME="$root"
if [ "${1:-}" = --for-tests ]; then
  shift
  # Cargo's own answer, so CARGO_TARGET_DIR and config files are honoured as in any build.
  meta="$(cargo metadata --format-version 1 --no-deps)"
  target="$(printf '%s' "$meta" | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')"
  if [ -z "$target" ]; then
    echo "build-cuda: error: cargo metadata gave no target_directory" >&2
    exit 1
  fi
  dir="$target/tmp/cuda-build"
  cargo build --release --locked --features cuda --bin descry --target-dir "$dir" "$@" >&2
  echo "$dir/release/descry"
  exit 0
fi
exec cargo build --release --locked --features cuda "$@"
