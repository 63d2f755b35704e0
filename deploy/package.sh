#!/usr/bin/env bash
# Builds the Debian packages of sltune from the Release tree in build/ (run
# deploy/setup.sh first) and lists what they hold:
#
#   bash deploy/package.sh                   # -> build/packages/sltune_VERSION_ARCH.deb
#                                            #    and build/packages/python3-sltune_VERSION_all.deb
#   bash deploy/package.sh --install-python  # ... then installs python3-sltune with apt
#   bash deploy/package.sh --wheel           # only the wheel: build/packages/sltune-VERSION-py3-none-any.whl
#
# The wheel holds the same modules as python3-sltune (the generated ones inside) and
# installs into any Python 3.11 environment with grpcio >= 1.51, protobuf >= 4.21 and
# numpy >= 1.24 (pyproject.toml), e.g. a venv: python3 -m venv --system-site-packages
# env && env/bin/pip install build/packages/sltune-*.whl.
#
# sltune installs sltuned, sltune (and sltune-agent when built) to /usr/bin, the
# systemd unit, an example config at /etc/sltune/sltuned.json (a conffile) and the
# docs; its postinst creates the system user and group `sltune`. Dependencies on
# Debian's shared libraries are computed by dpkg-shlibdeps. python3-sltune holds the
# Python client (import sltune) in /usr/lib/python3/dist-packages and depends on
# Debian's python3-grpcio, python3-protobuf and python3-numpy.
set -euo pipefail
install_python=0
wheel_only=0
for arg in "$@"; do
  case "$arg" in
    --install-python) install_python=1 ;;
    --wheel) wheel_only=1 ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "package.sh: unknown option '$arg' (try --help)" >&2; exit 2 ;;
  esac
done
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [[ ! -f "$repo_root/build/CMakeCache.txt" ]]; then
  echo "package.sh: no build tree at $repo_root/build: run 'bash deploy/setup.sh' first (it installs what" \
       "the build needs and configures build/), then this again" >&2
  exit 1
fi
cd "$repo_root/build"
if ((wheel_only)); then
  cmake --build . --target sltune_python
  mkdir -p packages
  # From a copy: setuptools leaves build/ and *.egg-info where it builds, which
  # must not land in build/python (the tests' package). Debian's setuptools and
  # wheel, nothing downloaded (--no-build-isolation --no-index).
  source_copy="$(mktemp -d)"
  trap 'rm -rf "$source_copy"' EXIT
  cp -r python/. "$source_copy"
  find "$source_copy" -name __pycache__ -prune -exec rm -rf {} +
  /usr/bin/python3 -m pip wheel --quiet --no-deps --no-build-isolation --no-index -w packages "$source_copy"
  echo "package.sh: built $(ls -t packages/sltune-*.whl | head -n 1)"
  exit 0
fi
cmake --build . -j"$(nproc)" --target sltuned sltune sltune_python
cpack -G DEB
for name in sltune python3-sltune; do
  deb="$(ls -t packages/${name}_*.deb | head -n 1)"
  echo "package.sh: built $deb"
  dpkg-deb --info "$deb" | sed -n '/Package:/,/Description:/p'
  dpkg-deb --contents "$deb" | awk '{print $6}'
done
if ((install_python)); then
  deb="$(ls -t packages/python3-sltune_*.deb | head -n 1)"
  as_root=()
  [[ "$(id -u)" -eq 0 ]] || as_root=(sudo)
  "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "./$deb"
  echo "package.sh: installed $deb: /usr/bin/python3 -c 'import sltune' works from any folder"
  first="$(command -v python3 || true)"
  if [[ -n "$first" && "$(readlink -f "$first")" != "$(readlink -f /usr/bin/python3)" ]]; then
    echo "package.sh: note: the python3 first on PATH is $first, not Debian's /usr/bin/python3: it does not" \
         "see /usr/lib/python3/dist-packages. Install the wheel into it instead:" \
         "bash deploy/package.sh --wheel, then $first -m pip install build/packages/sltune-*.whl" >&2
  fi
fi
