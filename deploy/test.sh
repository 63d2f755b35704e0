#!/usr/bin/env bash
# The README's test command: installs what is missing, builds Release into build/,
# then runs every test. ctest's summary is the last thing printed; the exit status
# is ctest's.
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"
bash deploy/setup.sh --tests
exec ctest --test-dir build --output-on-failure -j2
