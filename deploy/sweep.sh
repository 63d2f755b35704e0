#!/bin/bash
# Regenerates docs/tradeoffs.md and docs/tradeoffs/ (results.json, PNG plots):
# runs the built-in sweep plan (`sltune sweep plan` prints it) through sltuned
# (a private daemon unless one answers at $SLTUNE_SERVER), merges, reports.
# It names the project's page (`sweep report --doc docs/tradeoffs.md`): without
# --doc, `sltune sweep report` writes into ./sweep-report/ instead.
#
#   bash deploy/sweep.sh                 # all of it, SWEEP_SLICES slices one after another
#   SWEEP_SLICES=2 SWEEP_SLICE=1 bash deploy/sweep.sh   # only run slice 1/2 (e.g. on a second machine)
#   SWEEP_REPORT_ONLY=1 bash deploy/sweep.sh            # merge and report what is there
#
# Resumable: rerun after an interruption and only the missing points run.
# Extra arguments go to `sltune sweep run` (e.g. --iterations-scale 0.1 for a quick look;
# then keep the doc out of it with SWEEP_DOC=/tmp/tradeoffs.md SWEEP_FIGURES=/tmp/tradeoffs).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${SLTUNE_BIN:-build/bin}
OUT=${SWEEP_OUT:-sweep-out}
SLICES=${SWEEP_SLICES:-1}
PARALLEL=${SWEEP_PARALLEL:-2}
DOC=${SWEEP_DOC:-docs/tradeoffs.md}
FIGURES=${SWEEP_FIGURES:-docs/tradeoffs}
if [ -z "${SWEEP_REPORT_ONLY:-}" ]; then
  for ((i = 0; i < SLICES; i++)); do
    if [ -n "${SWEEP_SLICE:-}" ] && [ "$SWEEP_SLICE" != "$i" ]; then continue; fi
    "$BIN/sltune" sweep run --slice "$i/$SLICES" --out "$OUT/slice-$i" --parallel "$PARALLEL" --decode-repeats 3 "$@"
  done
  if [ -n "${SWEEP_SLICE:-}" ]; then exit 0; fi
fi
dirs=()
for ((i = 0; i < SLICES; i++)); do dirs+=("$OUT/slice-$i"); done
merge_flags=()
if [ -n "${SWEEP_REPORT_ONLY:-}" ]; then merge_flags+=(--allow-missing); fi
"$BIN/sltune" sweep merge "${dirs[@]}" "${merge_flags[@]}" -o "$OUT/merged.json"
"$BIN/sltune" sweep report "$OUT/merged.json" --doc "$DOC" --figures "$FIGURES"
