#!/usr/bin/env bash
# Adaptive subdivision against uniform meshes on the Cornell box (issue 14), 2 threads: worst group
# power error against a Richardson-extrapolated reference (bench/richardson.py: per group, from the
# uniform exact-shadow solves at diag/K, diag/2K and diag/4K, tolerance 1e-6, REF_LEVELS="K 2K 4K",
# default "30 60 120", with the observed order and the reference's own uncertainty), wall time,
# user CPU time, patches, and the solve's own error_estimate. wall_s and user_s: the whole process
# (read, mesh, solve, the error estimate, export); total_s: the report's timings_s.total.
# Writes bench/results/adaptive_cornell_box.txt and bench/results/adaptive_reference.txt.
#   bench/run_adaptive.sh [BUILD_DIR]      REF_DIR=folder keeps (and reuses) the three reference solves
#   (REF_DIR/exactK.csv, .time), PAIRS=0 skips the head-to-head section
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
exe=$build/app/cellrad
scene=data/cornell_box.obj
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
ref=${REF_DIR:-$work/ref}
mkdir -p "$ref"
# The bounding-box diagonal: the default patch size is diagonal / 40.
"$exe" solve "$scene" -q -o "$work/d.vtp" --tolerance 0.5
diag=$(python3 -c "import json; print(json.load(open('$work/d.json'))['patch_size_m'] * 40)")
size() { python3 -c "print($diag / $1)"; }
read -r r1 r2 r3 <<< "${REF_LEVELS:-30 60 120}"
for k in $r1 $r2 $r3; do
  if [ ! -s "$ref/exact$k.csv" ]; then
    /usr/bin/time -f "%e" -o "$ref/exact$k.time" "$exe" solve "$scene" --patch-size "$(size $k)" --shadows exact \
      --tolerance 1e-6 --threads 2 -q -o "$ref/exact$k.vtp" --faces-output "$ref/exact$k.csv"
  fi
done
python3 bench/richardson.py "$ref/exact$r1.csv" "$ref/exact$r2.csv" "$ref/exact$r3.csv" "$ref/richardson.csv" \
  > bench/results/adaptive_reference.txt
out=bench/results/adaptive_cornell_box.txt
{
  echo "# bench/run_adaptive.sh at $(git describe --always --dirty) on $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg); 2 threads"
  echo "# reference: Richardson from diag/$r1, $r2, $r3 exact, tolerance 1e-6 ($(cut -d' ' -f1 "$ref/exact$r1.time"), $(cut -d' ' -f1 "$ref/exact$r2.time"), $(cut -d' ' -f1 "$ref/exact$r3.time") s; bench/results/adaptive_reference.txt);"
  echo "#   its uncertainty: $(tail -1 bench/results/adaptive_reference.txt | sed 's/^# //'); diag/$r3 exact against it: $(python3 bench/group_error.py "$ref/exact$r3.csv" "$ref/richardson.csv")"
  printf "%-44s %8s %8s %8s %8s %12s %12s\n" setting patches wall_s user_s total_s group_error estimate
} > "$out"
run() {  # label, then solve options
  local label=$1; shift
  /usr/bin/time -f "%e %U" -o "$work/time" "$exe" solve "$scene" --threads 2 -q -o "$work/s.vtp" --faces-output "$work/s.csv" "$@"
  local wall user
  read -r wall user < "$work/time"
  local err est n total
  err=$(python3 bench/group_error.py "$work/s.csv" "$ref/richardson.csv" | cut -d' ' -f1)
  est=$(python3 -c "import json; print('%.3g' % json.load(open('$work/s.json'))['error_estimate']['total'])")
  n=$(python3 -c "import json; print(json.load(open('$work/s.json'))['patches'])")
  total=$(python3 -c "import json; print('%.3f' % json.load(open('$work/s.json'))['timings_s']['total'])")
  printf "%-44s %8s %8s %8s %8s %12.3g %12s\n" "$label" "$n" "$wall" "$user" "$total" "$err" "$est" | tee -a "$out"
}
for k in 10 20 30 35 40 50; do run "uniform diag/$k ray 1e-3" --patch-size "$(size $k)"; done
run "uniform diag/40 exact 1e-3" --patch-size "$(size 40)" --shadows exact
# a-priori (the default mode): direct-light levels L, the first C of them also at concave edges
# (--adaptive-corner-levels), optionally after a loose solve (--adaptive-coarse-tolerance).
ap() {  # k target levels corner_levels [coarse]
  local extra=() label="a-priori diag/$1 t $2 L$3 C$4"
  if [ -n "${5:-}" ]; then extra=(--adaptive-coarse-tolerance "$5"); label="$label coarse $5"; fi
  run "$label" --patch-size "$(size $1)" --adaptive --adaptive-target "$2" --adaptive-levels "$3" \
    --adaptive-corner-levels "$4" "${extra[@]}"
}
ap 20 1e-3 1 0
ap 20 1e-3 1 1
ap 20 3e-3 1 1
ap 15 1e-3 1 1
ap 17 1e-3 1 1
ap 17 3e-3 1 1
ap 15 1e-3 2 2
ap 10 1e-3 2 2
ap 20 1e-3 2 0
ap 20 1e-3 2 1
ap 25 1e-3 1 1
ap 30 1e-3 1 1
ap 20 1e-3 1 0 0.1
ap 20 1e-3 1 1 0.1
for l in 1 2; do run "resolve diag/20 t 1e-3 L$l" --patch-size "$(size 20)" --adaptive --adaptive-mode resolve --adaptive-target 1e-3 --adaptive-levels $l; done
echo "wrote $out"
[ "${PAIRS:-1}" = 0 ] && exit 0
# Equal wall time: pairs of similar cost run alternately, three rounds (the load changes between runs).
out=bench/results/adaptive_head_to_head.txt
{
  echo "# bench/run_adaptive.sh head to head at $(git describe --always --dirty), load $(cut -d' ' -f1 /proc/loadavg); 2 threads, three alternating rounds"
  printf "%-44s %8s %8s %8s %8s %12s %12s\n" setting patches wall_s user_s total_s group_error estimate
} > "$out"
for round in 1 2 3; do
  run "uniform diag/30 ray 1e-3" --patch-size "$(size 30)"
  run "a-priori diag/20 defaults" --patch-size "$(size 20)" --adaptive
  run "uniform diag/40 ray 1e-3" --patch-size "$(size 40)"
  run "a-priori diag/25 defaults" --patch-size "$(size 25)" --adaptive
  run "uniform diag/50 ray 1e-3" --patch-size "$(size 50)"
  run "a-priori diag/30 defaults" --patch-size "$(size 30)" --adaptive
done
echo "wrote $out"
