#!/usr/bin/env python3
"""descry exec plugin (protocol 1): `flow.lk_numpy`, dense pyramidal Lucas-Kanade optical
flow in NumPy. It has the ports of descry's flow family, so a graph swaps it in for
`flow.farneback` by editing one line (graphs/flow-python.yaml).

Protocol: descry writes one JSON line (a request), then the raw samples of every buffer the
request lists, and closes stdin; the plugin answers one JSON line and the raw samples of
every buffer it lists (C order, little-endian, like a NumPy array of that shape).
"""
import json
import sys

import numpy as np

MANIFEST = {
    "protocol": 1,
    "operators": [{
        "name": "flow.lk_numpy",
        "version": 1,
        "doc": "Dense pyramidal Lucas-Kanade optical flow in NumPy (exec plugin example): per pixel, the "
               "least-squares flow of a window, refined by warping over a coarse-to-fine pyramid; "
               "validity from a forward-backward check. Masks are accepted and not used.",
        "inputs": [
            {"name": "frames", "type": "frames", "doc": "the frames; flow for each consecutive pair", "required": True},
            {"name": "masks", "type": "masks", "doc": "object masks (accepted, not used)", "required": False},
        ],
        "outputs": [
            {"name": "flow", "type": "flow", "doc": "flow from each frame to the next", "required": True},
            {"name": "valid", "type": "masks", "doc": "255 where the forward-backward check passed", "required": False},
        ],
        "params": [
            {"name": "window", "type": "u32", "default": 9, "doc": "Side of the least-squares window in pixels (odd)."},
            {"name": "levels", "type": "u32", "default": 3, "doc": "Pyramid levels."},
            {"name": "iterations", "type": "u32", "default": 3, "doc": "Warping iterations per level."},
            {"name": "fb_threshold", "type": "f32", "default": 1.0, "doc": "Largest forward-backward distance of a valid pixel."},
        ],
    }],
}

DTYPES = {"uint8": np.uint8, "float32": np.float32}


def box(img, r):
    """Sum over a (2r+1)² window (edges replicated), by cumulative sums."""
    p = np.pad(img, r, mode="edge")
    c = np.zeros((p.shape[0] + 1, p.shape[1] + 1))
    c[1:, 1:] = p.cumsum(0).cumsum(1)
    n = 2 * r + 1
    return c[n:, n:] - c[:-n, n:] - c[n:, :-n] + c[:-n, :-n]


def sample(img, x, y):
    """Bilinear sample of img at float coordinates (clamped to the image)."""
    h, w = img.shape
    x = np.clip(x, 0, w - 1.001)
    y = np.clip(y, 0, h - 1.001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    return (img[y0, x0] * (1 - fx) * (1 - fy) + img[y0, x0 + 1] * fx * (1 - fy)
            + img[y0 + 1, x0] * (1 - fx) * fy + img[y0 + 1, x0 + 1] * fx * fy)


def down(img):
    h, w = img.shape[0] // 2 * 2, img.shape[1] // 2 * 2
    i = img[:h, :w]
    return 0.25 * (i[0::2, 0::2] + i[1::2, 0::2] + i[0::2, 1::2] + i[1::2, 1::2])


def lk(a, b, window, levels, iterations):
    pa, pb = [a], [b]
    for _ in range(levels - 1):
        if min(pa[-1].shape) < 2 * window:
            break
        pa.append(down(pa[-1]))
        pb.append(down(pb[-1]))
    u = np.zeros_like(pa[-1])
    v = np.zeros_like(pa[-1])
    r = window // 2
    for level in range(len(pa) - 1, -1, -1):
        ia, ib = pa[level], pb[level]
        if u.shape != ia.shape:
            u = 2 * np.kron(u, np.ones((2, 2)))[: ia.shape[0], : ia.shape[1]]
            v = 2 * np.kron(v, np.ones((2, 2)))[: ia.shape[0], : ia.shape[1]]
            u = np.pad(u, ((0, ia.shape[0] - u.shape[0]), (0, ia.shape[1] - u.shape[1])), mode="edge")
            v = np.pad(v, ((0, ia.shape[0] - v.shape[0]), (0, ia.shape[1] - v.shape[1])), mode="edge")
        gy, gx = np.gradient(ia)
        sxx, syy, sxy = box(gx * gx, r), box(gy * gy, r), box(gx * gy, r)
        det = sxx * syy - sxy * sxy
        ok = det > 1e-6
        ys, xs = np.mgrid[0: ia.shape[0], 0: ia.shape[1]].astype(np.float64)
        for _ in range(iterations):
            it = sample(ib, xs + u, ys + v) - ia
            bx, by = -box(gx * it, r), -box(gy * it, r)
            du = np.where(ok, (syy * bx - sxy * by) / np.where(ok, det, 1), 0)
            dv = np.where(ok, (sxx * by - sxy * bx) / np.where(ok, det, 1), 0)
            u, v = u + du, v + dv
    return u, v


def read_exact(stream, n):
    data = stream.read(n)
    if len(data) != n:
        raise ValueError(f"expected {n} bytes of samples, got {len(data)}")
    return data


def main():
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    request = json.loads(stdin.readline())
    if request.get("request") == "describe":
        stdout.write((json.dumps(MANIFEST) + "\n").encode())
        return
    ports = []
    for port in request["inputs"]:
        items = []
        for item in port:
            dtype = np.dtype(DTYPES[item["dtype"]]).newbyteorder("<")
            n = int(np.prod(item["shape"])) * dtype.itemsize
            items.append((item, np.frombuffer(read_exact(stdin, n), dtype=dtype).reshape(item["shape"])))
        ports.append(items)
    p = request["params"]
    frames = ports[0]
    if len(frames) < 2:
        stdout.write((json.dumps({"error": f"{len(frames)} frames give no pair; give at least two"}) + "\n").encode())
        return
    grey = [f[..., :3].astype(np.float64) @ np.array([0.299, 0.587, 0.114]) for _, f in frames]
    flows, valids, flow_bytes, valid_bytes = [], [], [], []
    for k in range(len(frames) - 1):
        u, v = lk(grey[k], grey[k + 1], int(p["window"]), int(p["levels"]), int(p["iterations"]))
        bu, bv = lk(grey[k + 1], grey[k], int(p["window"]), int(p["levels"]), int(p["iterations"]))
        h, w = u.shape
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        tx, ty = xs + u, ys + v
        back = np.hypot(u + sample(bu, tx, ty), v + sample(bv, tx, ty))
        inside = (tx >= 0) & (ty >= 0) & (tx <= w - 1) & (ty <= h - 1)
        valid = ((back <= float(p["fb_threshold"])) & inside).astype(np.uint8) * 255
        i, j = frames[k][0]["index"], frames[k + 1][0]["index"]
        flows.append({"dtype": "float32", "shape": [h, w, 2], "index": i, "index_to": j})
        flow_bytes.append(np.stack([u, v], -1).astype("<f4").tobytes())
        valids.append({"dtype": "uint8", "shape": [h, w, 1], "index": i, "index_to": i})
        valid_bytes.append(valid.tobytes())
    # Samples follow in the order the answer lists them: every flow field, then every mask.
    stdout.write((json.dumps({"outputs": [flows, valids]}) + "\n").encode())
    for b in flow_bytes + valid_bytes:
        stdout.write(b)
    stdout.flush()

if __name__ == "__main__":
    main()
