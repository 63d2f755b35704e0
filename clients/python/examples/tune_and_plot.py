#!/usr/bin/env python3
"""Tune K patterns on the virtual rig and plot the loss and the patterns.

A notebook-style script (each ``# %%`` is a cell): it starts a session on
``sim:board`` through a running sltuned, follows it to the end, and writes
``loss.png``, ``patterns.png`` and ``patterns.json`` (the file ``--patterns`` and
``sltune.load_patterns`` read). Run a daemon first (``sltuned &``), then

    python3 tune_and_plot.py [--server unix:/path/sltuned.sock] [--preset balanced] [--iterations N] [--out DIR]

Needs the sltune package (python3-sltune, README "Python") and python3-matplotlib.
"""

# %% Settings
import argparse
import os

import matplotlib

matplotlib.use("Agg")  # files, no display
import matplotlib.pyplot as plt
import numpy as np

import sltune

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--server", help="sltuned's address (default $SLTUNE_SERVER, else the default socket)")
parser.add_argument("--rig", default="sim:board")
parser.add_argument("--preset", default="balanced", help="the session preset (docs/presets.md recommends balanced)")
parser.add_argument("--iterations", type=int, default=0, help="0: the preset's")
parser.add_argument("--out", default=".", help="folder for loss.png, patterns.png and patterns.json")
args = parser.parse_args()

# %% Start a session and follow it
client = sltune.Client(args.server)
spec = dict(num_patterns=4, preset=args.preset)
if args.iterations:
    spec["iterations"] = args.iterations
session = client.start(args.rig, name="tune_and_plot", **spec)
total = session.info().total_iterations
print(f"session {session.id} on {args.rig}: preset {args.preset}, {total} iterations")
iterations, losses, heldout = [], [], []
for event in session.watch(max_rate=0):  # every iteration, for the curve
    if isinstance(event, sltune.IterationEvent):
        iterations.append(event.iteration)
        losses.append(event.loss)
        if (event.iteration + 1) % max(1, total // 10) == 0:
            print(f"  iteration {event.iteration + 1}/{total}  loss {event.loss:.4f}  "
                  f"ETA {event.eta_s:.0f} s")
    elif isinstance(event, sltune.MetricsEvent):
        heldout.append((event.iteration, event.metrics.exact))
    elif isinstance(event, sltune.StateEvent):
        print(f"  state {event.state}" + (f" ({event.reason})" if event.reason else ""))
info = session.info()
if info.state != "FINISHED":
    raise SystemExit(f"session {session.id} ended {info.state}: {info.error}")

# %% The loss curve, with the held-out exact fraction
figure, loss_axis = plt.subplots(figsize=(7, 4))
loss_axis.plot(iterations, losses, color="tab:blue", linewidth=1)
loss_axis.set_xlabel("iteration")
loss_axis.set_ylabel("training loss", color="tab:blue")
if heldout:
    exact_axis = loss_axis.twinx()
    exact_axis.plot(*zip(*heldout), "o-", color="tab:orange", markersize=3)
    exact_axis.set_ylabel("held-out exact fraction", color="tab:orange")
    exact_axis.set_ylim(0, 1)
loss_axis.set_title(f"{session.id} on {args.rig}")
figure.tight_layout()
loss_png = os.path.join(args.out, "loss.png")
figure.savefig(loss_png, dpi=120)

# %% The tuned patterns: one row per pattern, intensity against projector column
patterns = session.patterns()  # (K, N) float32 in [0, 1]
figure, axes = plt.subplots(patterns.shape[0], 1, figsize=(7, 1.2 * patterns.shape[0] + 0.6), sharex=True)
for k, axis in enumerate(np.atleast_1d(axes)):
    axis.plot(patterns[k], linewidth=0.8)
    axis.set_ylim(0, 1)
    axis.set_ylabel(f"p{k + 1}")
np.atleast_1d(axes)[-1].set_xlabel("projector column")
figure.suptitle(f"K = {patterns.shape[0]} tuned patterns, N = {patterns.shape[1]}")
figure.tight_layout()
patterns_png = os.path.join(args.out, "patterns.png")
figure.savefig(patterns_png, dpi=120)
patterns_json = os.path.join(args.out, "patterns.json")
sltune.save_patterns(patterns_json, patterns, session_id=session.id, rig=args.rig)

if info.last_metrics:
    print(f"held-out rows: {100 * info.last_metrics.exact:.1f}% exact")
print(f"wrote {loss_png}, {patterns_png} and {patterns_json}")
