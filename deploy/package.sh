#!/usr/bin/env bash
# Builds the Debian packages of sltune from the Release tree in build/ (run
# deploy/setup.sh first) and lists what they hold:
#
#   bash deploy/package.sh                   # -> build/packages/sltune_VERSION_ARCH.deb
#                                            #    and build/packages/python3-sltune_VERSION_all.deb
#   bash deploy/package.sh --install-python  # ... then installs python3-sltune with apt
#
# sltune installs sltuned, sltune (and sltune-agent when built) to /usr/bin, the
# systemd unit, an example config at /etc/sltune/sltuned.json (a conffile) and the
# docs; its postinst creates the system user and group `sltune`. Dependencies on
# Debian's shared libraries are computed by dpkg-shlibdeps. python3-sltune holds the
# Python client (import sltune) in /usr/lib/python3/dist-packages and depends on
# Debian's python3-grpcio, python3-protobuf and python3-numpy.
set -euo pipefail
install_python=0
for arg in "$@"; do
  case "$arg" in
    --install-python) install_python=1 ;;
    -h|--help) sed -n '2,14p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "package.sh: unknown option '$arg' (try --help)" >&2; exit 2 ;;
  esac
done
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root/build"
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
  echo "package.sh: installed $deb: python3 -c 'import sltune' works from any folder"
fi
