#!/bin/sh
# Install the Debian packages granprobe needs (idempotent; quick when all are present).
set -eu
PKGS="cmake g++ make pkg-config libeigen3-dev libsuitesparse-dev libnlopt-dev libnlopt-cxx-dev
coinor-libipopt-dev libhdf5-dev libcli11-dev libtoml11-dev nlohmann-json3-dev libgtest-dev
libgmock-dev libbenchmark-dev python3-matplotlib python3-numpy python3-dev pybind11-dev
libopenblas0-serial
clang libclang-rt-dev libopenmpi-dev openmpi-bin"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup-deps: installing:$missing"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
fi
