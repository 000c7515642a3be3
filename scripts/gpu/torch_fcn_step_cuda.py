"""The PyTorch reference training step (torch_fcn_step.py) on a CUDA GPU.

Imports the reference's network, loss and index generator unchanged from the CPU
reference script (--reference, default ../shared/bench/torch_fcn_step.py beside the clone),
runs the same workload on `cuda:0` — ResNet encoder, 6 transposed-conv decoder layers with
skips, L2-normalised output, 2000 matches / 8000 non-matches, margin 0.5, Adam lr 1e-4,
batch of 2, fp32 — and times each step with the device synchronised. Takes the reference's
arguments, so `descry bench train --torch-script` can run it in place of the CPU one.

Prints one JSON line: {"framework": "torch-cuda", ..., "median_ms", "min_ms", "peak_gpu_mib"}.
Needs the CUDA build of PyTorch (`pip install torch numpy`: the Linux wheels carry CUDA).
"""
import argparse
import importlib.util
import json
import os
import statistics
import time

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_REFERENCE = os.path.join(HERE, "..", "..", "..", "shared", "bench", "torch_fcn_step.py")


def load_reference(path):
    if not os.path.isfile(path):
        raise SystemExit(f"no reference script at {path}: pass --reference PATH to torch_fcn_step.py")
    spec = importlib.util.spec_from_file_location("torch_fcn_step", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--depth", type=int, default=34, choices=(18, 34))
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--dim", type=int, default=16)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--reference", default=os.environ.get("DESCRY_TORCH_REFERENCE", DEFAULT_REFERENCE))
    a = p.parse_args()
    if not torch.cuda.is_available():
        raise SystemExit("PyTorch sees no CUDA device (torch.cuda.is_available() is False)")
    ref = load_reference(a.reference)
    dev = torch.device("cuda:0")
    torch.manual_seed(0)
    blocks = (3, 4, 6, 3) if a.depth == 34 else (2, 2, 2, 2)
    model = ref.FCN(a.dim, blocks).train().to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    x = torch.randn(2, 3, a.height, a.width, device=dev)
    hw = a.height * a.width
    ia, ib = ref.lcg_indices(2000, hw, 1).to(dev), (ref.lcg_indices(2000, hw, 2) + hw).to(dev)
    na, nb = ref.lcg_indices(8000, hw, 3).to(dev), (ref.lcg_indices(8000, hw, 4) + hw).to(dev)

    def step():
        opt.zero_grad(set_to_none=True)
        loss = ref.contrastive_loss(model(x), ia, ib, na, nb)
        loss.backward()
        opt.step()
        return loss.item()  # synchronises

    for _ in range(a.warmup):
        step()
    torch.cuda.reset_peak_memory_stats(dev)
    times = []
    for _ in range(a.steps):
        torch.cuda.synchronize(dev)
        t0 = time.perf_counter()
        step()
        torch.cuda.synchronize(dev)
        times.append((time.perf_counter() - t0) * 1e3)
    print(json.dumps({
        "framework": "torch-cuda", "version": torch.__version__, "device": torch.cuda.get_device_name(dev),
        "depth": a.depth, "height": a.height, "width": a.width, "dim": a.dim,
        "median_ms": round(statistics.median(times), 2), "min_ms": round(min(times), 2),
        "peak_gpu_mib": round(torch.cuda.max_memory_allocated(dev) / 2**20, 1), "steps": a.steps,
    }))


if __name__ == "__main__":
    main()
