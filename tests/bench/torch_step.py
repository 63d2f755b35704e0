#!/usr/bin/python3
"""The PyTorch yardstick of the training step (issue 13, docs/performance.md).

The same ZNCC-NN_5 + L1 step as sltune_core_bench's: 46,080 pixels x 1024 columns
x K = 4, forward and backward by autograd (gradients for the patterns, the images
and the decoder's parameters), on the CPU with 2 threads; the median of 5 runs
after a warm-up. It reads the trained state the bench wrote, so both programs
compute the same numbers (the loss is printed beside the bench's):

    ./build/bin/sltune_core_bench --save-state /tmp/sltune-state > /tmp/core.json
    /usr/bin/python3 tests/bench/torch_step.py /tmp/sltune-state --tau 200 --tau 1000

Needs Debian's python3-torch (CPU), so Debian's /usr/bin/python3; not part of the build or of CI. Prints JSON.
"""
import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
import torch


def load(state_dir):
    with open(os.path.join(state_dir, "state.json")) as f:
        meta = json.load(f)

    def arr(name, shape):
        return torch.from_numpy(np.fromfile(os.path.join(state_dir, name), dtype="<f4").reshape(shape).copy())

    k, n, rows, width = meta["K"], meta["N"], meta["rows"], meta["width"]
    return (meta, arr("patterns.f32", (k, n)), arr("params.f32", (meta["layout"]["total"],)),
            arr("images.f32", (k, rows, width)), arr("truth.f32", (rows * width,)))


def response(raw, x, segments):
    """g(x): piecewise linear, g(0) = 0, segment increments softplus(raw), linear beyond the ends."""
    inc = torch.nn.functional.softplus(raw)
    knots = torch.cat([inc.new_zeros(1), torch.cumsum(inc, 0)])
    u = x * segments
    seg = torch.clamp(torch.floor(u), 0, segments - 1)
    t = u - seg
    seg = seg.long()
    return knots[seg] + t * inc[seg]


def residual(x, p, lay, prefix, dim):
    w1 = p[lay[prefix + "_w1"]:lay[prefix + "_w1"] + dim * dim].view(dim, dim)
    b1 = p[lay[prefix + "_b1"]:lay[prefix + "_b1"] + dim]
    w2 = p[lay[prefix + "_w2"]:lay[prefix + "_w2"] + dim * dim].view(dim, dim)
    b2 = p[lay[prefix + "_b2"]:lay[prefix + "_b2"] + dim]
    return x + torch.relu(x @ w1.T + b1) @ w2.T + b2


def normalise(y, eps):
    c = y - y.mean(dim=1, keepdim=True)
    return c / torch.sqrt((c * c).sum(dim=1, keepdim=True) + eps)


def step(meta, patterns, params, images, truth, tau):
    k, n, p, width = meta["K"], meta["N"], meta["p"], meta["width"]
    lay, dim, eps = meta["layout"], p * k, meta["zncc_epsilon"]
    half = p // 2
    # Features f[j * K + k]: neighbour j (offset j - p/2, clamped), pattern k.
    xs = torch.clamp(torch.arange(width)[:, None] + torch.arange(p)[None, :] - half, 0, width - 1)  # W x p
    pix = images[:, :, xs]                        # K x rows x W x p
    pix = pix.permute(1, 2, 3, 0).reshape(-1, dim)  # pixels x (p K)
    cols = torch.clamp(torch.arange(n)[:, None] + torch.arange(p)[None, :] - half, 0, n - 1)
    col = patterns[:, cols].permute(1, 2, 0).reshape(n, dim)
    col = response(params[lay["response"]:lay["response"] + meta["response_segments"]],
                                         col, meta["response_segments"])
    u = normalise(residual(pix, params, lay, "pixel", dim), eps)
    v = normalise(residual(col, params, lay, "column", dim), eps)
    valid = torch.isfinite(truth) & (truth >= 0) & (truth <= n - 1 + 0.5)
    u, g = u[valid], truth[valid]
    prob = torch.softmax(tau * (u @ v.T), dim=1)                          # pixels x N
    penalty = torch.abs(torch.arange(n, dtype=torch.float32)[None, :] - g[:, None])  # L1, columns
    loss = (prob * penalty).sum(dim=1).mean()
    loss.backward()
    return float(loss)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("state_dir")
    ap.add_argument("--tau", type=float, action="append")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    meta, patterns, params, images, truth = load(args.state_dir)
    out = {"torch": torch.__version__, "threads": torch.get_num_threads(), "cpu": platform.processor() or
           next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?"),
           "pixels": int(images.shape[1] * images.shape[2]), "N": meta["N"], "K": meta["K"], "steps": {}}
    for tau in args.tau or [200.0]:
        def run():
            pt, pa, im = (t.clone().requires_grad_(True) for t in (patterns, params, images))
            return step(meta, pt, pa, im, truth, tau)
        loss = run()  # warm-up
        times = []
        for _ in range(args.reps):
            t0 = time.perf_counter()
            run()
            times.append(time.perf_counter() - t0)
        out["steps"]["tau%d" % tau] = {"seconds_median": statistics.median(times), "seconds": times, "loss": loss}
    json.dump(out, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
