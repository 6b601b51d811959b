#!/usr/bin/env bash
# Includes go one way: each module may include only itself and the modules it depends on
# (docs/architecture.md). Prints every offending include and exits 1; a ctest entry (`layering`).
set -euo pipefail
cd "$(dirname "$0")/.."
declare -A allowed=(
  [core]="core"
  [meshing]="core meshing"
  [partition]="core meshing partition"
  [solver]="core meshing partition solver"
  [pipeline]="core meshing partition solver pipeline"
  [export]="core meshing partition solver export"
  [app]="core meshing partition solver pipeline export"
)
bad=0
for m in "${!allowed[@]}"; do
  while IFS= read -r hit; do
    file=${hit%%:*}
    dep=$(sed -E 's|.*#include <cellrad/([a-z_]+)/.*|\1|' <<<"$hit")
    if ! grep -qw "$dep" <<<"${allowed[$m]}"; then
      echo "$file: $m may not include $dep (${hit#*:})"
      bad=1
    fi
  done < <(grep -rn '#include <cellrad/' "$m" --include='*.h' --include='*.cpp' || true)
done
# Third-party types stay inside their module: CGAL in meshing/partition sources, VTK in export
# sources, Embree in the solver's sources; never in a public header.
for lib in CGAL vtk embree; do
  if hits=$(grep -rln "#include <$lib" */include 2>/dev/null); then
    echo "public headers include $lib: $hits"; bad=1
  fi
done
if hits=$(grep -rln '#include <vtk' --include='*.cpp' --include='*.h' core meshing partition solver pipeline app 2>/dev/null); then
  echo "VTK outside export: $hits"; bad=1
fi
if hits=$(grep -rln '#include <CGAL' --include='*.cpp' --include='*.h' core solver pipeline export app 2>/dev/null); then
  echo "CGAL outside meshing/partition: $hits"; bad=1
fi
[ $bad -eq 0 ] && echo "layering: includes go one way"
exit $bad
