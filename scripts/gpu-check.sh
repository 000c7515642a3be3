#!/usr/bin/env bash
# The GPU checks of descry's CUDA backends, on a machine with an NVIDIA GPU and its driver:
#   1. builds descry with the `cuda` feature (burn's cubecl CUDA backend, scripts/build-cuda.sh
#      after scripts/setup.sh --cuda; no CUDA toolkit: NVRTC comes from the nvidia wheels
#      PyTorch pulls in) and with `tch` against the CUDA
#      build of PyTorch's libtorch (a build folder of its own);
#   2. times a training step with `descry bench train` on CUDA beside PyTorch CUDA, in the
#      same run (scripts/gpu/torch_fcn_step_cuda.py, the CPU reference's workload on cuda:0);
#   3. runs the main job and the paper-size graph (--preset paper-size-best) on the GPU, each
#      with its wall time, peak GPU memory (nvidia-smi, sampled every 0.5 s) and its results.
# Everything goes to OUT (default runs/gpu-check/), with summary.txt for docs/operators.md.
#
#   scripts/gpu-check.sh [OUT]
#
# Needs: nvidia-smi, Python 3 with venv, and the Python package registry once (torch, numpy),
# or PYTHON=/path/to/python of an environment that has the CUDA build of torch already.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-runs/gpu-check}"
mkdir -p "$OUT"
SUMMARY="$OUT/summary.txt"
: > "$SUMMARY"
say() { echo "$*" | tee -a "$SUMMARY"; }

command -v nvidia-smi >/dev/null 2>&1 || { echo "gpu-check: error: no nvidia-smi: this machine has no NVIDIA driver" >&2; exit 1; }
say "gpu: $(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | head -1)"
say "date: $(date -u +%Y-%m-%dT%H:%MZ), commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')"

# PyTorch with CUDA (the reference, libtorch for `tch`, and NVRTC for cubecl).
if [ -z "${PYTHON:-}" ]; then
  venv="$OUT/venv"
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -c 'import torch, numpy' 2>/dev/null || "$venv/bin/pip" install --quiet torch numpy
  PYTHON="$venv/bin/python"
fi
"$PYTHON" -c 'import torch; assert torch.cuda.is_available(), "torch sees no GPU"; print("torch", torch.__version__, "cuda", torch.version.cuda)' | tee -a "$SUMMARY"
site=$("$PYTHON" -c 'import site; print(site.getsitepackages()[0])')
nvlibs=$(find "$site/nvidia" -maxdepth 2 -name lib -type d 2>/dev/null | tr '\n' ':')
export LD_LIBRARY_PATH="${nvlibs}$site/torch/lib:${LD_LIBRARY_PATH:-}"

# 1. Both backends. CUDA_BIN=path skips the `cuda` build and uses a descry built elsewhere
# with scripts/build-cuda.sh (a GPU machine without the package registries cannot install
# the LLVM that build links).
if [ -z "${CUDA_BIN:-}" ]; then
  t0=$(date +%s)
  scripts/build-cuda.sh
  say "build --features cuda: $(( $(date +%s) - t0 )) s"
  CUDA_BIN="${CARGO_TARGET_DIR:-target}/release/descry"
fi
t0=$(date +%s)
# torch-sys asks `python` (with VIRTUAL_ENV set) on PATH where PyTorch's libtorch is.
pybin=$(dirname "$PYTHON")
PATH="$pybin:$PATH" VIRTUAL_ENV="$(dirname "$pybin")" LIBTORCH_USE_PYTORCH=1 \
  CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}/tch-cuda" cargo build --release --features tch \
  || say "build --features tch: FAILED (see above)"
say "build --features tch (CUDA libtorch): $(( $(date +%s) - t0 )) s"

# Peak GPU memory while a command runs.
peak_of() {
  local log="$1"; shift
  nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits -lms 500 > "$log.mem" &
  local smi=$!
  local t0; t0=$(date +%s.%N)
  local rc=0
  "$@" > "$log" 2>&1 || rc=$?
  local t1; t1=$(date +%s.%N)
  kill "$smi" 2>/dev/null || true
  local peak; peak=$(sort -n "$log.mem" | tail -1)
  say "  wall $(echo "$t1 - $t0" | bc) s, peak GPU memory ${peak:-?} MiB, exit $rc (log $log)"
  return 0
}

# 2. A training step against PyTorch CUDA, in the same run.
say "bench train (cuda vs torch-cuda):"
"$CUDA_BIN" bench train --backends cuda --sizes 320x240,640x480 --steps 10 --warmup 3 \
  --torch-script scripts/gpu/torch_fcn_step_cuda.py --python "$PYTHON" 2>&1 | tee -a "$SUMMARY"

TCH_BIN="${CARGO_TARGET_DIR:-target}/tch-cuda/release/descry"
if [ -x "$TCH_BIN" ]; then
  say "bench train (tch-cuda: libtorch CUDA through burn):"
  "$TCH_BIN" bench train --backends tch-cuda --sizes 320x240,640x480 --steps 10 --warmup 3 2>&1 | tee -a "$SUMMARY"
fi

# 3. The main job and the paper-size graph on the GPU.
say "main job (graphs/train.yaml --backend cuda):"
peak_of "$OUT/main-job.log" "$CUDA_BIN" run graphs/train.yaml --backend cuda --no-progress --no-cache --out "$OUT/main-job"
grep -E 'eval_(same|other)|^    eval:|^total' "$OUT/main-job.log" | tee -a "$SUMMARY" || true
say "paper size (graphs/paper.yaml --preset paper-size-best --backend cuda):"
peak_of "$OUT/paper-size.log" "$CUDA_BIN" run graphs/paper.yaml --preset paper-size-best --backend cuda --no-progress --no-cache --out "$OUT/paper-size"
grep -E '^total' "$OUT/paper-size.log" | tee -a "$SUMMARY" || true
[ -f "$OUT/paper-size/nodes/results/results.md" ] && sed -n 1,40p "$OUT/paper-size/nodes/results/results.md" >> "$SUMMARY"
echo "gpu-check: done; $SUMMARY"
