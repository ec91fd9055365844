#!/usr/bin/env bash
# Installs every Debian package storesep builds and tests with. Idempotent:
# when everything is present it only checks and returns (no apt-get update).
set -euo pipefail

packages=(
  build-essential cmake make pkg-config
  libeigen3-dev libsundials-dev libnlopt-cxx-dev libceres-dev libhdf5-dev
  libgtest-dev libgmock-dev libtomlplusplus-dev libcli11-dev libspdlog-dev
  libfmt-dev libbenchmark-dev hdf5-tools nlohmann-json3-dev
  libopenmpi-dev openmpi-bin
)
# `make fuzz` only (scripts/install-deps.sh --fuzz): clang's libFuzzer.
if [ "${1:-}" = "--fuzz" ]; then packages+=(clang-14 libfuzzer-14-dev); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
