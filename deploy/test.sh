#!/usr/bin/env bash
# The README's test command: installs what is missing, builds Release into build/,
# then runs every test: ctest (the C++ tests), then pytest (the Python client's,
# tests/python, against a real sltuned of this build). pytest's summary line is the
# last thing printed; the exit status is non-zero when either failed.
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"
bash deploy/setup.sh --tests
status=0
ctest --test-dir build --output-on-failure -j2 || status=$?
# Debian's interpreter and its python3-grpcio (not one that happens to come first on PATH).
/usr/bin/python3 -m pytest -p no:cacheprovider -q -rfEs tests/python || status=$?
exit "$status"
