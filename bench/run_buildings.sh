#!/usr/bin/env bash
# Standard vs blocked (one cell per room) on multi-room buildings from ~10^4 to ~10^6 patches:
# solve time, rays, copies stopped by empty masks, peak RSS, unshot fraction, residual.
#
#   bash bench/run_buildings.sh                    # all sizes in SIZES, results in bench/results/buildings.txt
#   SIZES=1e4,1e5 bash bench/run_buildings.sh      # a subset
#   CELLRAD=build/app/cellrad THREADS=2 ...        # the binary and threads (default: build/app/cellrad, 2)
#   MASK_KINDS=portal,polygon ...                  # the blocked runs' --mask-kind, one run each (default: both)
#   RESIDUAL_SAMPLE=20000 ...                      # 1e5 and 1e6 too get --residual-sample K (the same K
#                                                  # patches for every solver of a size; default 0: none)
#
# Sizes (patch size 0.25 m; rooms 4 x 3 x 4 m, 0.2 m slabs, a door per interior wall, a lamp and
# furniture at 0.1 per m² per room; the closed building of scripts/make_building.py):
#   1e4  data/building_3x3.obj             9 rooms, converged to TOL (default 1e-3), with --residual
#   1e5  data/building_2x6x6.obj          72 rooms, the first SHOTS_1E5 shots (default 20000; 0: converged)
#   1e6  generated: 5 floors x 12 x 12   720 rooms, the first SHOTS_1E6 shots (default 3000; 0: converged)
# Converging 10^5 patches takes ~8 shots per patch (the 10^4 building: 94 547 shots for 11 718
# patches), far beyond minutes for the standard solver, so the larger ones compare the same number
# of shots; the residual (O(N²)) is computed only where it fits (RESIDUAL_MAX_PATCHES, 2e4).
# Both solvers of a size run one after the other, so their ratio comes from one run each.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
CELLRAD=${CELLRAD:-$ROOT/build/app/cellrad}
THREADS=${THREADS:-2}
TOL=${TOL:-1e-3}
SIZES=${SIZES:-1e4,1e5,1e6}
MASK_KINDS=${MASK_KINDS:-portal,polygon}
RESIDUAL_SAMPLE=${RESIDUAL_SAMPLE:-0}
SHOTS_1E5=${SHOTS_1E5:-20000}
SHOTS_1E6=${SHOTS_1E6:-3000}
OUT=${OUT:-$ROOT/bench/results/buildings.txt}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
[[ -x $CELLRAD ]] || { echo "run_buildings.sh: no cellrad binary at $CELLRAD (build the 'cellrad' target)" >&2; exit 1; }

run() {  # size scene grid max_shots residual(0/1)
  local size=$1 scene=$2 grid=$3 shots=$4 residual=$5
  IFS=, read -ra kinds <<< "$MASK_KINDS"
  for solver in standard "${kinds[@]/#/blocked-}"; do
    local args=(solve "$scene" --patch-size 0.25 --grid "$grid" --solver "${solver%%-*}" --threads "$THREADS"
                --tolerance "$TOL" -o "$WORK/out.vtp" --report "$WORK/$size-$solver.json" --progress never -q)
    [[ $solver == blocked-* ]] && args+=(--mask-kind "${solver#blocked-}")
    [[ $shots != 0 ]] && args+=(--max-shots "$shots")
    [[ $residual == 1 ]] && args+=(--residual)
    [[ $residual == 0 && $RESIDUAL_SAMPLE != 0 ]] && args+=(--residual-sample "$RESIDUAL_SAMPLE")
    echo "cellrad ${args[*]}" >&2
    /usr/bin/time -f "%M %U" -o "$WORK/rss" "$CELLRAD" "${args[@]}" || true
    read -r rss user < "$WORK/rss"
    python3 - "$WORK/$size-$solver.json" "$rss" "$size" "$solver" "$grid" "$user" >> "$WORK/rows" <<'EOF'
import json, sys
j = json.load(open(sys.argv[1]))
rss_mib = int(sys.argv[2]) / 1024
user_s = float(sys.argv[6])
b = j.get("blocked_stats", {})
stopped = b.get("copies_stopped_by_empty_mask", 0)
processed = b.get("copies_processed", 0)
res = j.get("mean_residual")
se = j.get("residual_standard_error", 0)
print(f"{sys.argv[3]:>4} {sys.argv[4]:>15} {sys.argv[5]:>7} {j['patches']:>8} {j['shots']:>7} "
      f"{'yes' if j['converged'] else 'no':>4} {j['unshot_fraction']:>9.3e} {j['timings_s']['solve']:>8.1f} {user_s:>7.1f} "
      f"{j['solver_stats']['rays'] / 1e6:>8.1f} {stopped:>9}/{processed:<9} {rss_mib:>8.0f} "
      f"{(f'{res:.3e}' + (f'+-{se:.1e}' if se else '') if isinstance(res, (int, float)) else '-'):>10} "
      f"{b.get('mask_region_vertices_max', '-') if b.get('mask_regions') else '-':>8}")
EOF
  done
}

IFS=, read -ra sizes <<< "$SIZES"
for size in "${sizes[@]}"; do
  case $size in
    1e4) run 1e4 "$ROOT/data/building_3x3.obj" 3x1x3 0 1 ;;
    1e5) run 1e5 "$ROOT/data/building_2x6x6.obj" 6x2x6 "$SHOTS_1E5" 0 ;;
    1e6) python3 "$ROOT/scripts/make_building.py" --out "$WORK/building_5x12x12.obj" --floors 5 --rooms 12x12 >&2
         run 1e6 "$WORK/building_5x12x12.obj" 12x5x12 "$SHOTS_1E6" 0 ;;
    *) echo "run_buildings.sh: unknown size '$size' (1e4, 1e5, 1e6)" >&2; exit 2 ;;
  esac
done

mkdir -p "$(dirname "$OUT")"
{
  echo "# bench/run_buildings.sh (SIZES=$SIZES TOL=$TOL THREADS=$THREADS), $(date -u +%FT%TZ), $(git -C "$ROOT" rev-parse --short HEAD)"
  echo "# solve s: the solve phase (wall); user s: the whole process's user CPU (/usr/bin/time; with --residual"
  echo "# it includes the residual's O(N²)), the better measure on a shared machine; rays: M pair rays cast (mask rays not included); stopped: copies stopped by"
  echo "# empty masks / copies processed; RSS: peak resident MiB of the whole process; residual: --residual's mean (+- a standard error: --residual-sample);"
  echo "# max vtx: polygon masks, the most vertices in one face region"
  printf "%4s %15s %7s %8s %7s %4s %9s %8s %7s %8s %19s %8s %10s %8s\n" size solver grid patches shots conv unshot "solve s" "user s" "rays M" "stopped/copies" "RSS MiB" residual "max vtx"
  cat "$WORK/rows"
} > "$OUT.tmp"
mv "$OUT.tmp" "$OUT"
cat "$OUT"
