#!/usr/bin/env bash
# Sets up a fresh Debian machine for descry: installs the system packages it builds
# against (OpenCV 4.6 and clang for the OpenCV bindings), then builds descry in release
# mode. Safe to re-run: packages already present are skipped. (contrib brings the
# `optflow` module: TV-L1 and DeepFlow.)
#
#   scripts/setup.sh              install packages, then `cargo build --release`
#   scripts/setup.sh --deps-only  install packages only (CI)
set -euo pipefail
cd "$(dirname "$0")/.."

# fontconfig + a TrueType font: text in the PNG charts (plotters).
# python3 + numpy: the example out-of-process plugin (plugins/examples/python).
packages=(pkg-config clang libclang-dev libopencv-dev libopencv-contrib-dev libfontconfig1-dev fonts-dejavu-core python3 python3-numpy)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  echo "setup: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The example plugin runs whichever `python3` comes first on PATH. When that is not Debian's
# (a pyenv or virtualenv Python, say), Debian's python3-numpy is invisible to it: give it
# NumPy from the Python package registry.
if ! python3 -c 'import numpy' >/dev/null 2>&1; then
  echo "setup: $(command -v python3) lacks NumPy; installing it with pip"
  python3 -m pip install --quiet numpy || {
    echo "setup: error: could not install NumPy for $(command -v python3); install it, or put /usr/bin first on PATH" >&2
    exit 1
  }
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: error: cargo is not installed; install Rust (https://rustup.rs) and re-run" >&2
  exit 1
fi

if [ "${1:-}" != "--deps-only" ]; then
  cargo build --release --locked
  echo "setup: built ${CARGO_TARGET_DIR:-target}/release/descry"
fi
