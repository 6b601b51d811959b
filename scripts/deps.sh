#!/usr/bin/env bash
# Installs the Debian 12 packages cellrad builds with, if any is missing, then configures and
# builds in Release under build/. Idempotent: a second run re-uses the build.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(cmake ninja-build g++ pkg-config
          libcgal-dev libopenmesh-dev libvtk9-dev libboost-test-dev
          libembree-dev libtbb-dev libcli11-dev nlohmann-json3-dev libbenchmark-dev libeigen3-dev)

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

missing=()
for p in "${PACKAGES[@]}"; do
  installed "$p" || missing+=("$p")
done
# Debian's ParaView (python3-paraview, which `paraview` recommends) conflicts with python3-vtk9,
# which libvtk9-dev depends on: installing one makes apt remove the other. Say so before apt does.
paraview_conflict() {
  cat >&2 <<'MSG'
cellrad: Debian's ParaView packages (paraview / python3-paraview) conflict with libvtk9-dev,
         which cellrad builds with (through python3-vtk9): installing libvtk9-dev would make apt
         remove ParaView. Nothing was changed. Either
           - use ParaView from its own binaries (https://www.paraview.org/download/: they carry
             their own VTK and run beside libvtk9-dev), after `apt-get remove python3-paraview
             paraview`, then run this script again; or
           - build cellrad in a container or another machine without Debian's ParaView.
MSG
  exit 3
}

if [ ${#missing[@]} -gt 0 ]; then
  if printf '%s\n' "${missing[@]}" | grep -qx libvtk9-dev && { installed python3-paraview || installed paraview; }; then
    paraview_conflict
  fi
  echo "cellrad: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  # Never let apt remove a package to make room (any other conflict): a dry run names them first,
  # and --no-remove makes apt abort rather than remove.
  removals=$(apt-get -s install --no-install-recommends "${missing[@]}" 2>/dev/null | awk '/^Remv /{print $2}' | tr '\n' ' ')
  if [ -n "$removals" ]; then
    case " $removals " in *" paraview "*|*" python3-paraview "*) paraview_conflict ;; esac
    echo "cellrad: installing ${missing[*]} would remove: $removals; nothing was changed (remove them yourself if you mean it)" >&2
    exit 3
  fi
  $SUDO apt-get install -y --no-remove --no-install-recommends "${missing[@]}" ||
    { $SUDO apt-get update && $SUDO apt-get install -y --no-remove --no-install-recommends "${missing[@]}"; }
fi

# CI (CI=true) builds with warnings as errors: a fresh build has none.
werror=OFF; [ "${CI:-}" = "true" ] && werror=ON
if [ ! -f build/build.ninja ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCELLRAD_WERROR=$werror
fi
cmake --build build --parallel "$(nproc)"
