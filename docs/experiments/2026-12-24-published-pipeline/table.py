"""The main job's held-out figures per mask source, mean ± std over a sweep's draws.

    python3 table.py NAME=SWEEP_DIR [NAME=SWEEP_DIR ...]

Reads each sweep's results.csv (eval_same, eval_other: fp_image, fp_object, median_px,
pck3/5/10) and each variant's nodes/segment/iou.json (the masks' IoU against the exact ones).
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


print("| masks | mask IoU | held-out video | " + " | ".join(FIGS) + " |")
print("|---|---:|---|" + "---:|" * len(FIGS))
for arg in sys.argv[1:]:
    name, path = arg.split("=", 1)
    rows = [r for r in csv.DictReader(open(f"{path}/results.csv")) if r["status"] == "succeeded"]
    ious = [json.load(open(p))["mean_iou"] for p in sorted(glob.glob(f"{path}/v*/nodes/segment/iou.json"))]
    for node, label in [("eval_same", "training background"), ("eval_other", "unseen background")]:
        cells = [text([float(r[f"{node} {f}"]) for r in rows if r.get(f"{node} {f}")]) for f in FIGS]
        print(f"| {name} ({len(rows)} draws) | {text(ious)} | {label} | " + " | ".join(cells) + " |")
