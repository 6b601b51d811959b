#!/usr/bin/env bash
# Each solve's own error_estimate (total and parts) on the four data scenes, ray shadows, tolerance
# 1e-3, diag/10, diag/20 and diag/40, beside the worst group power error the sweeps measured for
# the same setting (bench/results/sweep_<scene>.csv, against their diag/40 exact references; at
# diag/40 that error holds visibility and tolerance only, the estimate also the mesh's); est_s:
# timings_s.error_estimate (the marking pass and the convergence bound's factors).
# Writes bench/results/error_estimate.txt.   bench/run_error_estimate.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
exe=${1:-build}/app/cellrad
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
out=bench/results/error_estimate.txt
{
echo "# bench/run_error_estimate.sh at $(git describe --always --dirty); ray shadows, tolerance 1e-3, 2 threads"
printf "%-18s %6s %8s %10s %10s %12s %14s %10s %8s\n" scene division patches measured estimate convergence discretisation visibility est_s
for scene in cornell_box room_model bunny_room largeroom_model; do
  "$exe" solve "data/$scene.obj" -q -o "$work/d.vtp" --tolerance 0.5
  diag=$(python3 -c "import json; print(json.load(open('$work/d.json'))['patch_size_m'] * 40)")
  for k in ${DIVISIONS:-10 20 40}; do
    "$exe" solve "data/$scene.obj" --threads 2 -q -o "$work/s.vtp" --patch-size "$(python3 -c "print($diag / $k)")"
    python3 -c "
import csv, json
j = json.load(open('$work/s.json')); e = j['error_estimate']
m = [r['group_power_max_error'] for r in csv.DictReader(l for l in open('bench/results/sweep_$scene.csv') if not l.startswith('#'))
     if r['division'] == '$k' and r['shadows'] == 'ray' and float(r['tolerance']) == 1e-3 and r['partitions'] == '1']
print('%-18s %6d %8d %10s %10.3g %12.3g %14.3g %10.3g %8.3f' % ('$scene', $k, j['patches'], '%.3g' % float(m[0]) if m else '-',
      e['total'], e['convergence'], e['discretisation'], e['visibility'], j['timings_s']['error_estimate']))"
  done
done
} | tee "$out"
