#!/usr/bin/env bash
# Issue 13's 69 k-face benchmark: the Stanford bunny closed by a floor (scripts/make_full_bunny.py,
# from Debian glmark2-data's bunny.obj: apt-get install glmark2-data) as a sparse view-factor
# matrix at --ff-tol 1e-4, computed sparse (-o .npz: no N² buffer). Per run: user and sys CPU s,
# wall s and max RSS MiB (/usr/bin/time), the stored entries, the memory check's estimate, row
# sums, from the run's report.
# Usage: bash bench/run_sparse.sh [path/to/cellrad]   (default build/app/cellrad)
#   BUNNIES="1000 5000 0" (0: all 69 662 triangles), SHADOWS="sampled exact", THREADS=1
# Writes bench/results/sparse.txt. In CI (CI set) it skips: it is a bench.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -n "${CI:-}" ]]; then
  echo "bench/run_sparse.sh: skipped in CI (a benchmark)"
  exit 0
fi
CELLRAD=${1:-build/app/cellrad}
BUNNIES=${BUNNIES:-"1000"}
SHADOWS=${SHADOWS:-"sampled exact"}
THREADS=${THREADS:-1}
[[ -f /usr/share/glmark2/models/bunny.obj ]] || { echo "bench/run_sparse.sh: apt-get install glmark2-data" >&2; exit 1; }
OUT=bench/results/sparse.txt
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
{
echo "# bench/run_sparse.sh, $(date -u +%Y-%m-%dT%H:%MZ), $(git rev-parse --short HEAD), $(nproc) cores," \
     "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# bunny_tris shadows threads user_s sys_s wall_s rss_MiB rows entries estimated_entries row_sum_min row_sum_max"
for n in $BUNNIES; do
  obj="$WORK/bunny$n.obj"
  if [[ $n == 0 ]]; then python3 scripts/make_full_bunny.py "$obj" >/dev/null
  else python3 scripts/make_full_bunny.py "$obj" --decimate "$n" >/dev/null; fi
  for s in $SHADOWS; do
    /usr/bin/time -f '%U %S %e %M' -o "$WORK/t" "$CELLRAD" viewfactors "$obj" -q --ff-tol 1e-4 --shadows "$s" \
      --threads "$THREADS" -o "$WORK/F.npz"
    read -r u sy w r < "$WORK/t"
    python3 - "$WORK/F.json" "$n" "$s" "$THREADS" "$u" "$sy" "$w" "$r" <<'PYEOF'
import json, sys
j = json.load(open(sys.argv[1]))
n, s, t, u, sy, w, r = sys.argv[2:]
st = j["storage"]
print(n if n != "0" else "all", s, t, u, sy, w, int(r) // 1024, j["rows"], st["entries_stored"],
      "%.4g" % st["estimated_entries"], "%.9f" % j["row_sum_min"], "%.9f" % j["row_sum_max"])
PYEOF
  done
done
} | tee "$OUT"
