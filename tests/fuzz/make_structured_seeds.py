#!/usr/bin/env python3
"""Writes the structure-aware inputs of the JSON harnesses (docs/reliability.md).

    python3 tests/fuzz/make_structured_seeds.py     # from the repository root

libFuzzer's mutations rarely grow an input to thousands of nested brackets,
so the shapes that once crashed sltuned (issue 27: 10^5 levels of "[" in a
calibration) are given to it: corpus/NAME/structured-* are small seeds of
each shape (nesting just past core::kMaxJsonDepth and at 1000 levels, long
arrays, huge and tiny numbers, long strings) that the fuzzer mutates from, and
regressions/NAME/deep-* the 10^5-level inputs of the finding, replayed by
ctest in every tree. The output is deterministic; rerun it after changing it.
"""
import os
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)))
DEEP = 100_000  # the finding: 200 KB of brackets


def nest(levels, inner="0", kind="array"):
    if kind == "array":
        return "[" * levels + inner + "]" * levels
    return '{"a":' * levels + inner + "}" * levels


def long_array(count):
    return "[" + ",".join(str(i % 97) for i in range(count)) + "]"


HUGE = ["1e400", "-1e400", "18446744073709551616", "-9223372036854775809", "5e-324", "1e-400", "0.0"]

# How each harness frames its input: JSON text -> the harness's bytes.
FRAMES = {
    "calibration_json": lambda text: text,
    "scene": lambda text: text,
    "daemon_config": lambda text: text,
    "tuning_spec": lambda text: text,
    "penalty": lambda text: "\x01" + text,  # odd first byte: a penalty table
    "pattern_files": lambda text: "\x00" + text,  # first byte 0: JSON
    # session.json, status.json, progress.jsonl separated by NUL bytes
    "session_files": lambda text: text + "\x00{}\x00",
}

# Where a value sits in a document the harness would otherwise accept.
PLACES = {
    "calibration_json": ['{"format": %s}', '{"format": "sltune-calibration", "version": 1, "camera": %s}',
                         '{"format": "sltune-calibration", "version": 1, "poses": [%s]}'],
    "scene": ['{"camera": %s}', '{"objects": [%s]}'],
    "daemon_config": ['{"rigs": %s}', '{"tcp": %s}'],
    "tuning_spec": ['{"penalty_table": {"offsets": %s}}', '{"num_patterns": %s}'],
    "penalty": ['{"offsets": %s, "values": [1]}', '{"offsets": [0], "values": [1], "default": %s}'],
    "pattern_files": ['{"format": "sltune-patterns", "version": 1, "patterns": %s}'],
    "session_files": ['{"format": "sltune-session", "id": "s-1", "rig": "sim:board", "checkpoint_interval": 5, '
                      '"spec": %s}'],
}


def write(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data.encode("latin-1"))


def main():
    for name, frame in FRAMES.items():
        corpus = os.path.join(ROOT, "corpus", name)
        regressions = os.path.join(ROOT, "regressions", name)
        for f in os.listdir(corpus) if os.path.isdir(corpus) else []:
            if f.startswith("structured-"):
                os.remove(os.path.join(corpus, f))
        seeds = {
            "nest-65": nest(65),
            "nest-1000-objects": nest(1000, kind="object"),
            "array-10000": long_array(10_000),
            "string-5000": '"' + "x" * 5000 + '"',
        }
        for i, place in enumerate(PLACES[name]):
            seeds["nest-65-at-%d" % i] = place % nest(65)
            seeds["array-10000-at-%d" % i] = place % long_array(10_000)
            for j, number in enumerate(HUGE):
                seeds["number-%d-at-%d" % (j, i)] = place % number
        for key, text in seeds.items():
            write(os.path.join(corpus, "structured-" + key), frame(text))
        write(os.path.join(regressions, "deep-array-100k"), frame(nest(DEEP)))
        for i, place in enumerate(PLACES[name]):
            write(os.path.join(regressions, "deep-value-100k-at-%d" % i), frame(place % nest(DEEP, kind="array")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
