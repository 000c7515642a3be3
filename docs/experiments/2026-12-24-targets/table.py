"""Tabulates the on-object figures of `descry sweep graphs/dataset.yaml` runs.

    python3 table.py NAME=SWEEP_DIR [NAME=SWEEP_DIR ...]

Reads each sweep's results.csv; prints, per Table 1 cell (and Test 1), ours as mean ± std
over the seeds and dense SIFT (the same in every seed): fp_image, fp_object, median_px,
PCK@10. After the table, per run: on how many of the 21 on-object (cell, figure) pairs
(fp_object, median_px, PCK@10 in Test 1 and the six Table 1 cells) ours beats dense SIFT on
the seeds' mean.
"""
import csv
import statistics
import sys

CELLS = [("e1", "Test 1, consecutive"), ("e2_{m}_same_tt", "same bg, Tr-Tr"), ("e2_{m}_same_tx", "same bg, Tr-Te"),
         ("e2_{m}_same_xx", "same bg, Te-Te"), ("e2_{m}_diff_tt", "diff. bg, Tr-Tr"), ("e2_{m}_diff_tx", "diff. bg, Tr-Te"),
         ("e2_{m}_diff_xx", "diff. bg, Te-Te")]
FIGS = ["fp_image", "fp_object", "median_px", "pck10"]


def node(cell, method):
    return f"e1_{method}" if cell == "e1" else cell.format(m=method)


def values(rows, key):
    return [float(r[key]) for r in rows if r.get(key) not in (None, "")]


def mean(rows, key):
    v = values(rows, key)
    return statistics.mean(v) if v else None


def sift_beaten(rows):
    """(beaten, compared) over the on-object figures; lower is better but for PCK@10."""
    beaten = compared = 0
    for cell, _ in CELLS:
        for fig in ["fp_object", "median_px", "pck10"]:
            ours, sift = mean(rows, f"{node(cell, 'ours')} {fig}"), mean(rows, f"{node(cell, 'sift')} {fig}")
            if ours is None or sift is None:
                continue
            compared += 1
            beaten += ours > sift if fig == "pck10" else ours < sift
    return beaten, compared


def cell_text(rows, key):
    v = values(rows, key)
    if not v:
        return "—"
    return f"{statistics.mean(v):.2f}" if len(v) == 1 or statistics.pstdev(v) == 0 else f"{statistics.mean(v):.2f} ± {statistics.stdev(v):.2f}"


print("| run | cell | method | " + " | ".join(FIGS) + " |")
print("|---|---|---|" + "---:|" * len(FIGS))
tallies = []
for arg in sys.argv[1:]:
    name, path = arg.split("=", 1)
    rows = [r for r in csv.DictReader(open(f"{path}/results.csv")) if r["status"] == "succeeded"]
    for cell, label in CELLS:
        for method in ["ours", "sift"]:
            n = node(cell, method)
            figs = [cell_text(rows, f"{n} {f}") for f in FIGS]
            print(f"| {name} ({len(rows)} seeds) | {label} | {method} | " + " | ".join(figs) + " |")
    tallies.append((name, *sift_beaten(rows)))
print()
for name, beaten, compared in tallies:
    print(f"{name}: dense SIFT beaten on {beaten} of {compared} on-object figures")
