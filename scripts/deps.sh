#!/usr/bin/env bash
# Installs the Debian 12 packages cellrad builds with, if any is missing, then configures and
# builds in Release under build/. Idempotent: a second run re-uses the build.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(cmake ninja-build g++ pkg-config
          libcgal-dev libopenmesh-dev libvtk9-dev libboost-test-dev
          libembree-dev libtbb-dev libcli11-dev nlohmann-json3-dev libbenchmark-dev libeigen3-dev)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "cellrad: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get install -y --no-install-recommends "${missing[@]}" ||
    { $SUDO apt-get update && $SUDO apt-get install -y --no-install-recommends "${missing[@]}"; }
fi

# CI (CI=true) builds with warnings as errors: a fresh build has none.
werror=OFF; [ "${CI:-}" = "true" ] && werror=ON
if [ ! -f build/build.ninja ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCELLRAD_WERROR=$werror
fi
cmake --build build --parallel "$(nproc)"
