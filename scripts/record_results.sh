#!/usr/bin/env bash
# Records every numeric result of the shipped scenes (radiosity, energies, solver counters,
# view-factor matrices) into OUTDIR as files whose bytes must not change under a refactoring:
# the .vtp and .npy/.csv outputs as written (the .vtp without the field data `command_line` and
# `settings`, which name this run's paths and thread count), the JSON reports without timings,
# memory and paths, the ParaView scripts without the path they were written at.
#   bash scripts/record_results.sh OUTDIR [CELLRAD]    then    diff -r OLD NEW
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(realpath -m "$1"); exe=${2:-./build/app/cellrad}
mkdir -p "$out"
strip_json() {  # drop what varies run to run: wall times, memory, paths, thread count
  python3 - "$1" <<'PY'
import json, sys
p = sys.argv[1]
d = json.load(open(p))
def clean(x):
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()
                if k not in ("timings_s", "peak_rss_MiB", "outputs", "input", "threads", "seconds",
                             "time_s", "build_s", "shoot_s", "elapsed_s")}
    if isinstance(x, list):
        return [clean(v) for v in x]
    return x
json.dump(clean(d), open(p, "w"), indent=1, sort_keys=True)
PY
}
strip_vtp() {  # Debian's VTK Python (python3-vtk9, with libvtk9-dev) is the system interpreter's
  /usr/bin/python3 - "$1" <<'PY'
import sys, vtk
r = vtk.vtkXMLPolyDataReader(); r.SetFileName(sys.argv[1]); r.Update()
pd = r.GetOutput()
for name in ("command_line", "settings"):
    pd.GetFieldData().RemoveArray(name)
w = vtk.vtkXMLPolyDataWriter(); w.SetFileName(sys.argv[1]); w.SetInputData(pd)
w.SetDataModeToBinary(); w.SetCompressorTypeToZLib()
if w.Write() != 1:
    sys.exit("cannot rewrite " + sys.argv[1])
PY
}
solve() {  # name scene args...
  local name=$1 scene=$2; shift 2
  "$exe" solve "$scene" -o "$out/$name.vtp" --report "$out/$name.json" -q "$@"
  strip_json "$out/$name.json"
  strip_vtp "$out/$name.vtp"
  sed -i '/^WRITTEN_AT = /d' "$out/$name.pvpython.py"
}
for s in cornell_box room_model bunny_room largeroom_model; do solve "$s" "data/$s.obj"; done
for s in data/tests/*.obj; do solve "test_$(basename "$s" .obj)" "$s"; done
solve room_p1_blocked data/room_model.obj --solver blocked --partitions 1 --tolerance 1e-4
solve room_p1_standard data/room_model.obj --solver standard --tolerance 1e-4
solve room_p4_portal data/room_model.obj --partitions 4
solve room_p4_octahedral data/room_model.obj --partitions 4 --mask-kind octahedral
solve room_p4_exact data/room_model.obj --partitions 4 --visibility exact
solve cornell_p8_exact data/cornell_box.obj --partitions 8 --visibility exact --residual
solve cornell_noreuse data/cornell_box.obj --no-ray-reuse --cache-mb 0
vf() {  # name scene args...
  local name=$1 scene=$2; shift 2
  "$exe" viewfactors "$scene" -o "$out/$name.csv" --report "$out/$name.json" -q "$@"
  strip_json "$out/$name.json"
}
vf vf_cornell data/cornell_box.obj
vf vf_cornell_groups data/cornell_box.obj --by group
vf vf_cornell_q4 data/cornell_box.obj --ff-order 4
vf vf_squares data/tests/parallel_squares.obj --ff-tol 1e-9
vf vf_furnace_closure data/tests/white_furnace.obj --ff-order 2 --enforce-closure
"$exe" viewfactors data/cornell_box.obj --dense -o "$out/vf_cornell_dense.npy" --report "$out/vf_cornell_dense.json" -q
strip_json "$out/vf_cornell_dense.json"
"$exe" check data/room_model.obj --report "$out/check_room.json" --vtk "$out/check_room.vtp" > /dev/null || true
strip_json "$out/check_room.json"
echo "recorded $(ls "$out" | wc -l) files in $out"
