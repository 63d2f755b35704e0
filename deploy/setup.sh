#!/usr/bin/env bash
# Sets up a Debian 12 machine for sltune and builds it.
#
#   sudo bash deploy/setup.sh              # install packages, build Release into build/
#   sudo bash deploy/setup.sh --sanitize   # ... build an ASan/UBSan Debug tree into build-asan/
#   sudo bash deploy/setup.sh --fuzz       # ... build the libFuzzer harnesses (clang) into build-fuzz/
#   sudo bash deploy/setup.sh --tests      # ... also what the tests use (Open3D, pytest, Slurm), as deploy/test.sh does
#   sudo bash deploy/setup.sh --sim-only   # ... without the libcamera, X11 and GenICam backends (nor their packages)
#   sudo bash deploy/setup.sh --file-by-file  # ... each source its own compile (no unity build)
#
# Idempotent: packages that are already installed are left alone, and when all of them
# are present apt is not touched at all (no update, no install). The build is incremental.
# Works from any directory; run it as root, or as a user who may use sudo.
set -euo pipefail

usage() {
  sed -n '2,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
}

sanitize=0
fuzz=0
tests=0
sim_only=0
file_by_file=0
for arg in "$@"; do
  case "$arg" in
    --tests) tests=1 ;;
    --sanitize) sanitize=1 ;;
    --fuzz) fuzz=1 ;;
    --sim-only) sim_only=1 ;;
    --file-by-file) file_by_file=1 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "setup.sh: unknown option '$arg' (try --help)" >&2; exit 2 ;;
  esac
done

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

# Every Debian package the build and the tests need.
packages=(
  build-essential cmake pkg-config git
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libopencv-dev libspdlog-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libopenblas-dev libcli11-dev libeigen3-dev
  libassimp-dev assimp-testmodels
  openssl
  # The Python client (clients/python) and its example's plots.
  python3-grpcio python3-protobuf python3-numpy python3-matplotlib
)
if ((!sim_only)); then
  # The hardware backends (SLTUNE_WITH_LIBCAMERA, SLTUNE_WITH_X11, SLTUNE_WITH_GENICAM)
  # and the X server their tests start (tests/devices/hw_x11_test.cc). Debian 12's
  # aravis-0.8.pc requires libusb-1.0 without libaravis-dev depending on its -dev
  # package: without libusb-1.0-0-dev pkg-config finds no aravis-0.8.
  packages+=(libcamera-dev libx11-dev libaravis-dev libusb-1.0-0-dev xvfb xauth matchbox-window-manager)
fi
if ((tests)); then
  # A real consumer of the scan files (tests/clients/read_scan_open3d.py), and the
  # Python client's tests (tests/python): test-side only. A single-node Slurm 22.05 for
  # deploy/slurm/sweep.sbatch (tests/python/test_slurm.py starts its own daemons; the
  # packages' services are not used), the Job API's models for deploy/k8s/*.yaml.
  # pip, venv and wheel: tests/python/test_wheel.py builds the wheel and installs it into a venv.
  packages+=(python3-pip python3-venv python3-wheel python3-setuptools)
  packages+=(python3-open3d python3-pytest slurmctld slurmd slurm-client munge python3-kubernetes python3-yaml)
  # Aravis's GigE Vision camera simulator, arv-fake-gv-camera-0.8 (tests/devices/genicam/).
  packages+=(aravis-tools)
fi
if ((fuzz)); then
  # libFuzzer is clang's: -fsanitize=fuzzer links libclang_rt.fuzzer from libclang-rt-14-dev.
  packages+=(clang-14 libclang-rt-14-dev)
fi

missing=()
for pkg in "${packages[@]}"; do
  status="$(dpkg-query -W -f='${db:Status-Status}' "$pkg" 2>/dev/null || true)"
  if [[ "$status" != "installed" ]]; then
    missing+=("$pkg")
  fi
done

if ((${#missing[@]} > 0)); then
  echo "setup.sh: installing ${#missing[@]} missing package(s): ${missing[*]}"
  if [[ "$(id -u)" -eq 0 ]]; then
    as_root=()
  elif command -v sudo >/dev/null 2>&1; then
    as_root=(sudo)
  else
    echo "setup.sh: packages are missing and this is neither root nor a user with sudo" >&2
    exit 1
  fi
  "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
  "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive \
    apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "setup.sh: all ${#packages[@]} packages present"
fi

jobs="$(nproc)"
# The same options every time, so that a tree is what this run's flags say (a
# backend's default, -U..., is ON when its package is found).
options=()
if ((sim_only)); then
  options+=(-DSLTUNE_WITH_LIBCAMERA=OFF -DSLTUNE_WITH_X11=OFF -DSLTUNE_WITH_GENICAM=OFF)
else
  options+=(-USLTUNE_WITH_LIBCAMERA -USLTUNE_WITH_X11 -USLTUNE_WITH_GENICAM)
fi
if ((file_by_file)); then
  options+=(-DSLTUNE_UNITY_BUILD=OFF)
else
  options+=(-DSLTUNE_UNITY_BUILD=ON)
fi
if ((fuzz)); then
  # Only the harnesses and what they link (tests/fuzz/CMakeLists.txt); ASan/UBSan on.
  CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-g1 \
    -DSLTUNE_FUZZ=ON -DSLTUNE_BUILD_TESTS=OFF -DSLTUNE_BUILD_BENCH=OFF "${options[@]}"
  cmake --build build-fuzz -j"$jobs" --target sltune_fuzzers
elif ((sanitize)); then
  # The benchmarks are not tests: the sanitizer tree skips them.
  # -g1: line tables for the sanitizers' stack traces without full debug info,
  # which roughly halves compile and link time of the gRPC-heavy files.
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-g1 -DSLTUNE_SANITIZE=ON \
    -DSLTUNE_BUILD_BENCH=OFF "${options[@]}"
  cmake --build build-asan -j"$jobs"
else
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "${options[@]}"
  cmake --build build -j"$jobs"
fi
