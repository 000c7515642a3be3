"""Held-out figures per mask source, mean ± std over a sweep's draws.

    python3 table.py [--evals NODE=LABEL,...] [--segments NODE,...] NAME=SWEEP_DIR [...]

Reads each sweep's results.csv (per evaluation node: fp_image, fp_object, median_px,
pck3/5/10) and each variant's nodes/<segment>/iou.json (the masks' IoU against the exact
ones). Defaults fit the main job (eval_same, eval_other; segment).
"""
import csv
import glob
import json
import statistics
import sys

FIGS = ["fp_image", "fp_object", "median_px", "pck3", "pck5", "pck10"]


def text(v):
    if not v:
        return "—"
    if len(v) == 1:
        return f"{v[0]:.2f}"
    return f"{statistics.mean(v):.2f} ± {statistics.stdev(v):.2f}"


args = sys.argv[1:]
evals = [("eval_same", "training background"), ("eval_other", "unseen background")]
segments = ["segment"]
while args and args[0].startswith("--"):
    flag, value = args[0], args[1]
    args = args[2:]
    if flag == "--evals":
        evals = [tuple(e.split("=", 1)) for e in value.split(",")]
    elif flag == "--segments":
        segments = value.split(",")
print("| masks | mask IoU | evaluation | " + " | ".join(FIGS) + " |")
print("|---|---|---|" + "---:|" * len(FIGS))
for arg in args:
    name, path = arg.split("=", 1)
    rows = [r for r in csv.DictReader(open(f"{path}/results.csv")) if r["status"] == "succeeded"]
    ious = []
    for seg in segments:
        v = [json.load(open(p))["mean_iou"] for p in sorted(glob.glob(f"{path}/v*/nodes/{seg}/iou.json"))]
        ious.append(f"{seg} {text(v)}" if len(segments) > 1 else text(v))
    for node, label in evals:
        cells = [text([float(r[f"{node} {f}"]) for r in rows if r.get(f"{node} {f}")]) for f in FIGS]
        print(f"| {name} ({len(rows)} draws) | {'; '.join(ious)} | {label} | " + " | ".join(cells) + " |")
