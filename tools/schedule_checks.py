#!/usr/bin/python3
"""Measurements of issue 18 that a sweep (one train and one test rig) does not make.

    /usr/bin/python3 tools/schedule_checks.py robust -o docs/tradeoffs/schedule-robust.json
    /usr/bin/python3 tools/schedule_checks.py warm -o docs/tradeoffs/schedule-warm.json

robust: each preset on the low-SNR and subsurface scenes (sim:corner, sim:wax)
and the realistic board, with held-out metrics every 25 iterations and up to 3
non-finite roll-backs allowed (so that one would be counted, not fatal). The
robustness rule of the issue: no roll-back, and after iteration 100 the
held-out exact fraction never falls by more than 5 points between two
evaluations. Also the contrast the patterns reach (their range and standard
deviation).

warm: a rig whose projector differs (gamma 1.8 instead of 2.2, defocus 1.2
pixels instead of 0.6: a scene file derived from sim:board) tuned cold and
warm-started from a `balanced` session on sim:board; how many captures each
needs to first reach the cold run's final held-out exact fraction (at the
evaluations, every 25 iterations).

Starts the build's sltuned privately (build/bin/sltuned) on a temporary
socket; the Python package comes from build/python. Prints a table and writes
the JSON given by -o.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("SLTUNE_BUILD", os.path.join(ROOT, "build"))
sys.path.insert(0, os.path.join(BUILD, "python"))

import numpy as np  # noqa: E402
import sltune  # noqa: E402

EVAL_INTERVAL = 25


def start_daemon(folder, scene_dir):
    ready = os.path.join(folder, "ready.json")
    log = open(os.path.join(folder, "sltuned.log"), "w")
    process = subprocess.Popen([os.path.join(BUILD, "bin", "sltuned"), "--state-dir", os.path.join(folder, "state"),
                                "--listen", os.path.join(folder, "s.sock"), "--ready-file", ready,
                                "--max-running-virtual", "2", "--scene-dir", scene_dir, "--log-format", "plain"],
                               stdout=log, stderr=subprocess.STDOUT)
    for _ in range(300):
        if os.path.exists(ready):
            return process, "unix:" + os.path.join(folder, "s.sock")
        if process.poll() is not None:
            break
        time.sleep(0.1)
    raise SystemExit("sltuned did not start: " + open(os.path.join(folder, "sltuned.log")).read()[-2000:])


def contrast(patterns):
    v = np.asarray(patterns, dtype=np.float64).ravel()
    return {"min": float(v.min()), "max": float(v.max()), "std": float(v.std())}


def start_session(client, rig, spec, warm_start=None):
    session = client.start(rig, warm_start=warm_start, eval_interval=EVAL_INTERVAL, nonfinite_retries=3, **spec)
    return (session, rig, spec)


def run_session(client, rig, spec, warm_start=None):
    return collect(start_session(client, rig, spec, warm_start))


def collect(started):
    """Follows one session to its end; returns its record (metrics per evaluation, roll-backs, captures)."""
    session, rig, spec = started
    evaluations, rollbacks, captures_at = [], 0, {}
    for event in session.watch(max_rate=0):  # every iteration: none coalesced, no roll-back missed
        if isinstance(event, sltune.IterationEvent):
            rollbacks += event.rollbacks
            captures_at[event.iteration] = event.captures
        elif isinstance(event, sltune.MetricsEvent):
            evaluations.append({"iteration": event.iteration, "exact": event.metrics.exact})
        elif isinstance(event, sltune.StateEvent) and event.state in ("FINISHED", "FAILED", "STOPPED"):
            break
    info = session.info()
    for e in evaluations:  # the captures made before that evaluation's iteration was trained
        e["captures"] = captures_at.get(e["iteration"] - 1, 0)
    return {"session": session.id, "rig": rig, "spec": spec, "state": info.state, "reason": info.state_reason,
            "iterations": info.iteration, "captures": info.captures, "rollbacks": rollbacks,
            "evaluations": evaluations, "contrast": contrast(session.patterns()), "session_obj": session}


def largest_drop_after(evaluations, start):
    drops = [a["exact"] - b["exact"] for a, b in zip(evaluations, evaluations[1:]) if a["iteration"] >= start]
    return max([0.0] + drops)


def robust(client, out):
    rigs = ["sim:corner", "sim:wax"]
    presets = ["fast", "balanced", "accurate"]
    rows = []
    # All started at once: the daemon runs two at a time and queues the rest.
    started = [(rig, preset, start_session(client, rig, {"preset": preset})) for rig in rigs for preset in presets]
    for rig, preset, handle in started:
        r = collect(handle)
        r.pop("session_obj")
        r["largest_drop_after_100"] = largest_drop_after(r["evaluations"], 100)
        r["final_exact"] = r["evaluations"][-1]["exact"] if r["evaluations"] else float("nan")
        r["robust"] = r["state"] == "FINISHED" and r["rollbacks"] == 0 and r["largest_drop_after_100"] <= 0.05
        rows.append(r)
        c = r["contrast"]
        print(f"{rig:15} {preset:9} {r['state']:9} it {r['iterations']:5} captures {r['captures']:6} "
              f"held-out exact {100 * r['final_exact']:5.1f}% largest drop after 100: "
              f"{100 * r['largest_drop_after_100']:4.1f} points, roll-backs {r['rollbacks']}, "
              f"patterns [{c['min']:.2f}, {c['max']:.2f}] std {c['std']:.3f} -> "
              f"{'robust' if r['robust'] else 'NOT ROBUST'}", flush=True)
    return {"kind": "robust", "eval_interval": EVAL_INTERVAL, "rows": rows}


def variant_scene(folder):
    text = sltune_preset_text("board")
    scene = json.loads(text)
    scene["description"] = "sim:board with a different projector: gamma 1.8 (not 2.2), defocus 1.2 (not 0.6)"
    scene["projector"]["gamma"] = 1.8
    scene["projector"]["defocus"] = 1.2
    path = os.path.join(folder, "board_variant.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)
    return "sim:" + path


def sltune_preset_text(name):
    with open(os.path.join(ROOT, "devices", "sim", "presets", name + ".json")) as f:
        return f.read()


def first_reaching(evaluations, level):
    for e in evaluations:
        if e["exact"] >= level:
            return e
    return None


def warm(client, out, folder):
    rig = variant_scene(folder)
    source_started = start_session(client, "sim:board", {"preset": "balanced"})
    cold_started = start_session(client, rig, {"preset": "balanced"})  # runs beside the source
    source = collect(source_started)
    rows = {"source": {k: v for k, v in source.items() if k != "session_obj"}}
    hot = run_session(client, rig, {"preset": "balanced"}, warm_start=source["session_obj"])
    cold = collect(cold_started)
    level = cold["evaluations"][-1]["exact"]
    reached_cold, reached_warm = first_reaching(cold["evaluations"], level), first_reaching(hot["evaluations"], level)
    for name, r in (("cold", cold), ("warm", hot)):
        r.pop("session_obj")
        rows[name] = r
    rows["level"] = level
    rows["cold_reaches_at"] = reached_cold
    rows["warm_reaches_at"] = reached_warm
    # Captures to first reach each level (held-out exact at the evaluations).
    rows["levels"] = []
    for target in (0.90, 0.93, 0.94, 0.95, level):
        c, w = first_reaching(cold["evaluations"], target), first_reaching(hot["evaluations"], target)
        rows["levels"].append({"level": target, "cold": c, "warm": w})
        print(f"  {100 * target:5.1f}%: cold at {c['captures'] if c else '-'} captures, warm at "
              f"{w['captures'] if w else '-'}" + (f": saves {c['captures'] - w['captures']}" if c and w else ""))
    print(f"variant rig: cold start final held-out exact {100 * level:.1f}% after {cold['captures']} captures, "
          f"first reached at iteration {reached_cold['iteration']} ({reached_cold['captures']} captures)")
    if reached_warm:
        print(f"warm start from {source['session']} reaches it at iteration {reached_warm['iteration']} "
              f"({reached_warm['captures']} captures): saves {reached_cold['captures'] - reached_warm['captures']} "
              f"captures; its own final {100 * hot['evaluations'][-1]['exact']:.1f}%")
    else:
        print(f"warm start never reached it: its final {100 * hot['evaluations'][-1]['exact']:.1f}%")
    print("warm start's first evaluation (iteration 0): "
          f"{100 * hot['evaluations'][0]['exact']:.1f}% (cold: {100 * cold['evaluations'][0]['exact']:.1f}%)")
    return {"kind": "warm", "eval_interval": EVAL_INTERVAL, "rig": rig, "result": rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=["robust", "warm"])
    parser.add_argument("-o", "--out", required=True, help="JSON file to write")
    args = parser.parse_args()
    folder = tempfile.mkdtemp(prefix="slsc-", dir="/tmp")  # short: a unix socket path has 108 bytes
    process, address = start_daemon(folder, folder)
    try:
        client = sltune.Client(address)
        started = time.time()
        result = robust(client, args.out) if args.what == "robust" else warm(client, args.out, folder)
        result["wall_s"] = time.time() - started
        result["finished_utc"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        result["command"] = "/usr/bin/python3 tools/schedule_checks.py " + args.what + " -o " + args.out
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
    finally:
        process.terminate()
        process.wait(timeout=30)
        subprocess.run(["rm", "-rf", folder])


if __name__ == "__main__":
    main()
