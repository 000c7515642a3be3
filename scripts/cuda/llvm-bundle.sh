#!/usr/bin/env bash
# Lays out Debian's LLVM 22 (package llvm-22-dev) as the LLVM bundle that burn's CUDA runtime
# (cubecl-cuda, through cubecl-llvm's build script and tracel-llvm-bundler) expects, so that
# `cargo build --features cuda` needs no download from outside the package registries.
#
# The bundler looks for $XDG_DATA_HOME/tracel/tracel-llvm-VERSION/ with a sentinel file in
# it, and asks that folder's bin/llvm-config for headers and static libraries. This script
# makes that folder under ${DESCRY_TOOLS:-~/.cache/descry/tools}/llvm: include/ and lib/ are
# links to Debian's, bin/llvm-config wraps Debian's (naming system libraries by -l rather
# than by path, which the bundler's parser needs). scripts/build-cuda.sh builds with
# XDG_DATA_HOME pointing there. descry's cubecl compiles CUDA kernels through NVRTC
# (cubecl's `cuda-cpp`), so LLVM is linked but not on the kernels' path.
set -euo pipefail
cd "$(dirname "$0")/../.."
llvm=/usr/lib/llvm-22
if [ ! -x "$llvm/bin/llvm-config" ] || [ ! -f "$llvm/lib/libLLVMCore.a" ] || [ ! -f "$llvm/lib/libPolly.a" ]; then
  echo "llvm-bundle: error: $llvm has no llvm-config or static libraries; install llvm-22-dev and libpolly-22-dev (scripts/setup.sh --cuda)" >&2
  exit 1
fi
version=$(awk '/^name = "tracel-llvm-bundler"$/ {getline; gsub(/version = |"/, ""); print; exit}' Cargo.lock)
if [ -z "$version" ]; then
  echo "llvm-bundle: error: Cargo.lock names no tracel-llvm-bundler; nothing to lay out" >&2
  exit 1
fi
root="${DESCRY_TOOLS:-$HOME/.cache/descry/tools}/llvm"
bundle="$root/tracel/tracel-llvm-$version"
mkdir -p "$bundle/bin"
ln -sfn "$llvm/include" "$bundle/include"
ln -sfn "$llvm/lib" "$bundle/lib"
tmp="$bundle/bin/.llvm-config.$$"
cat > "$tmp" <<WRAP
#!/bin/sh
# Debian's LLVM 22 standing in for cubecl's LLVM bundle (scripts/cuda/llvm-bundle.sh).
$llvm/bin/llvm-config "\$@" | sed 's#[^ ]*/lib\\([A-Za-z0-9_+-]*\\)\\.so#-l\\1#g'
WRAP
chmod +x "$tmp"
# The bundler's build script reruns whenever the sentinel changes, and with it every crate
# above it (most of burn's CUDA tree, half an hour on 2 cores). So a layout that is already
# there, for the same LLVM and the same wrapper, is left untouched; the sentinel records both.
sentinel="$bundle/.tracel-llvm-installed"
llvm_version="$("$llvm/bin/llvm-config" --version)"
stamp="llvm $llvm_version, wrapper $(sha256sum < "$tmp" | cut -d' ' -f1)"
if cmp -s "$tmp" "$bundle/bin/llvm-config" && [ "$(cat "$sentinel" 2>/dev/null)" = "$stamp" ]; then
  rm -f "$tmp"
  echo "llvm-bundle: $bundle is laid out already (Debian's LLVM $llvm_version)"
  exit 0
fi
mv -f "$tmp" "$bundle/bin/llvm-config"
printf '%s\n' "$stamp" > "$sentinel.$$"
mv -f "$sentinel.$$" "$sentinel"
echo "llvm-bundle: $bundle (Debian's LLVM $llvm_version)"
