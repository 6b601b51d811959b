#!/usr/bin/env bash
# Adaptive subdivision against uniform meshes on the Cornell box (issue 14), 2 threads: worst group
# power error against a fine exact-shadow reference (diag/80, --shadows exact, tolerance 1e-6; its
# own error stated by comparing it with diag/40 at the same settings), wall time, patches, and the
# solve's own error_estimate. wall_s: the whole process (read, mesh, solve, the error estimate,
# export); total_s: the report's timings_s.total (without the estimate's pass). Writes bench/results/adaptive_cornell_box.txt.
#   bench/run_adaptive.sh [BUILD_DIR]      REF_DIR=folder keeps (and reuses) the two reference solves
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
for k in 40 80; do
  if [ ! -s "$ref/exact$k.csv" ]; then
    /usr/bin/time -f "%e" -o "$ref/exact$k.time" "$exe" solve "$scene" --patch-size "$(size $k)" --shadows exact \
      --tolerance 1e-6 --threads 2 -q -o "$ref/exact$k.vtp" --faces-output "$ref/exact$k.csv"
  fi
done
out=bench/results/adaptive_cornell_box.txt
{
  echo "# bench/run_adaptive.sh at $(git describe --always --dirty) on $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg); 2 threads"
  echo "# reference: diag/80 exact, tolerance 1e-6, $(cat "$ref/exact80.time") s; diag/40 exact against it: $(python3 bench/group_error.py "$ref/exact40.csv" "$ref/exact80.csv")"
  printf "%-44s %8s %8s %8s %12s %12s\n" setting patches wall_s total_s group_error estimate
} > "$out"
run() {  # label, then solve options
  local label=$1; shift
  local t0 t1
  t0=$(date +%s.%N)
  "$exe" solve "$scene" --threads 2 -q -o "$work/s.vtp" --faces-output "$work/s.csv" "$@"
  t1=$(date +%s.%N)
  local err est n total
  err=$(python3 bench/group_error.py "$work/s.csv" "$ref/exact80.csv" | cut -d' ' -f1)
  est=$(python3 -c "import json; print('%.3g' % json.load(open('$work/s.json'))['error_estimate']['total'])")
  n=$(python3 -c "import json; print(json.load(open('$work/s.json'))['patches'])")
  total=$(python3 -c "import json; print('%.3f' % json.load(open('$work/s.json'))['timings_s']['total'])")
  printf "%-44s %8s %8.3f %8s %12.3g %12s\n" "$label" "$n" "$(python3 -c "print($t1 - $t0)")" "$total" "$err" "$est" | tee -a "$out"
}
for k in 10 20 40; do run "uniform diag/$k ray 1e-3" --patch-size "$(size $k)"; done
run "uniform diag/40 exact 1e-3" --patch-size "$(size 40)" --shadows exact
for t in 5e-3 1e-3; do
  for l in 1 2 3; do run "adaptive diag/10 target $t levels $l ray" --patch-size "$(size 10)" --adaptive --adaptive-target $t --adaptive-levels $l; done
done
for t in 2e-3 1e-3; do
  for l in 1 2; do run "adaptive diag/20 target $t levels $l ray" --patch-size "$(size 20)" --adaptive --adaptive-target $t --adaptive-levels $l; done
done
run "adaptive diag/10 target 5e-3 levels 2 exact" --patch-size "$(size 10)" --adaptive --adaptive-levels 2 --shadows exact
echo "wrote $out"
