#!/usr/bin/env bash
# Runs the libFuzzer harnesses of tests/fuzz (built by `deploy/setup.sh --fuzz`
# into build-fuzz/; docs/reliability.md).
#
#   bash deploy/fuzz.sh [--seconds S] [--jobs J] [--out DIR] [--build TREE] [NAME...]
#
# Each harness (default: all of them) runs for S seconds (default 30), J at a
# time (default: the number of cores), with ASan/UBSan, on its seed corpus
# tests/fuzz/corpus/NAME plus what earlier runs into the same DIR found
# (DIR/corpus/NAME; DIR defaults to build-fuzz/fuzz-runs). Prints a line per
# harness (executions, executions per second, coverage, corpus) and exits 1
# when any harness crashed, leaked, hung or broke a property; the input that
# did it and the log stay in DIR (crash-*, NAME.log). TREE: where the
# harnesses are (default build-fuzz; TREE/bin/fuzz_NAME).
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

seconds=30
jobs="$(nproc)"
out=build-fuzz/fuzz-runs
tree=build-fuzz
names=()
while (($#)); do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --build) tree="$2"; shift 2 ;;
    -h|--help) sed -n '2,15p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
    *) names+=("$1"); shift ;;
  esac
done
if ((${#names[@]} == 0)); then
  for dir in tests/fuzz/corpus/*/; do names+=("$(basename "$dir")"); done
fi
for name in "${names[@]}"; do
  if [[ ! -x "$tree/bin/fuzz_$name" ]]; then
    echo "fuzz.sh: $tree/bin/fuzz_$name is missing: run 'bash deploy/setup.sh --fuzz' first" >&2
    exit 2
  fi
done
mkdir -p "$out"

# The largest input each harness is given: what the API or the file's reader
# takes, so that the fuzzer may reach the sizes and nestings a client can send
# (libFuzzer's own default is a few KB when the corpus is small, which never
# tried the 200 KB of nesting that once crashed sltuned; issue 27).
max_len_of() {
  case "$1" in
    scene) echo $((16 << 20)) ;;                       # kMaxSceneFileBytes (server/src/rig_access.h)
    calibration_json) echo $((1 << 20)) ;;             # kMaxCalibrationFileBytes, Scan/Decode's calibration_json
    # Frames and images: 4 MiB (a 2048 x 1024 16-bit frame). The daemon takes
    # messages up to 64 MiB, but these parsers check the header's sizes against
    # the bytes first and then walk pixels alike, so larger inputs only run slower.
    pattern_files|frame_codec|camera_image) echo $((4 << 20)) ;;
    remote_spec) echo 4096 ;;                          # a rig spec: at most 4096 bytes (tuner.proto)
    *) echo $((1 << 20)) ;;                            # specs, penalty tables, configs, session files, checkpoints
  esac
}

# One harness: S seconds, then its final statistics as one line in $out/NAME.result.
run_one() {
  local name="$1" corpus="$out/corpus/$1" log="$out/$1.log"
  mkdir -p "$corpus"
  local dict=()
  [[ -f "tests/fuzz/dict/$name.dict" ]] && dict=(-dict="tests/fuzz/dict/$name.dict")
  local status=0
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$tree/bin/fuzz_$name" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len="$(max_len_of "$name")" \
      -print_final_stats=1 -artifact_prefix="$out/crash-$name-" "${dict[@]}" \
      "$corpus" "tests/fuzz/corpus/$name" >"$log" 2>&1 || status=$?
  local executions speed done_line
  executions="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  speed="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)"
  done_line="$(grep -E '^#[0-9]+[[:space:]]+DONE' "$log" | tail -1 || true)"
  local cov ft corp
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$done_line")"
  ft="$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$done_line")"
  corp="$(sed -n 's/.* corp: \([0-9]*\/[0-9]*[a-zA-Z]*\).*/\1/p' <<<"$done_line")"
  if ((status == 0)); then
    printf '%-16s ok      %10s runs %7s/s  cov %5s  ft %6s  corpus %s\n' \
      "$name" "${executions:-?}" "${speed:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" >"$out/$name.result"
  else
    printf '%-16s FAILED  exit %s after %s runs: see %s\n' "$name" "$status" "${executions:-?}" "$log" \
      >"$out/$name.result"
    grep -E 'ERROR|SUMMARY|fuzz check failed|Test unit written' "$log" | head -5 | sed 's/^/    /' >>"$out/$name.result"
  fi
  return "$status"
}

echo "fuzz.sh: ${#names[@]} harness(es), ${seconds} s each, ${jobs} at a time; logs in $out"
failed=0
running=0
for name in "${names[@]}"; do
  if ((running >= jobs)); then
    wait -n || failed=1
    running=$((running - 1))
  fi
  run_one "$name" &
  running=$((running + 1))
done
while ((running > 0)); do
  wait -n || failed=1
  running=$((running - 1))
done
for name in "${names[@]}"; do cat "$out/$name.result"; done
if ((failed)); then
  echo "fuzz.sh: FAILED (a crash, leak, hang or broken property; the input is kept in $out)" >&2
  exit 1
fi
echo "fuzz.sh: all ${#names[@]} harnesses ran ${seconds} s each without a failure"
