#!/usr/bin/env bash
# cellrad viewfactors against NIST View3D 3.5 (issue 13's speed benchmarks), every number from
# this one run on this machine:
#   the unit cube, inward normals, each face split N x N (N = 10 and 30: 600 and 5400 surfaces),
#   written here as an OBJ for cellrad and as a .vs3 for View3D (same surfaces, same order);
#   View3D at eps 1e-6 (its smallest; encl=0: no row-sum normalisation); cellrad at its default
#   (--ff-tol 1e-6), at --ff-abs-tol 1e-7 (a pair also stops when its error bound is below 1e-7),
#   at View3D's measured per-entry error as a bound (--ff-abs-tol 3e-7 < 3.4e-7) on 1 and 2
#   threads, at --ff-abs-tol 1e-6 (looser than View3D's measured error, to show where the bound
#   stands), and at --ff-tol 1e-9; all against a tight cellrad
#   reference (--ff-tol 1e-10): max per-entry error, max |row sum - 1|, CPU seconds (user + sys),
#   wall seconds and max RSS from /usr/bin/time -v, and the 1- and 2-thread matrices compared
#   byte for byte.
# View3D built here with (no CMake in that repository; -DLOGGING makes it write its output):
#   gcc -O2 -fcommon -DANSI -DLOGGING -w -I. -o view3d ctrans.c heap.c polygn.c savevf.c viewobs.c \
#     viewunob.c getdat.c misc.c readvf.c readvs.c test3d.c view3d.c viewpp.c common.c view2d.c \
#     test2d.c v3main.c -lm
# Goals (issue 13; not asserted): cube 30 x 30 at per-entry error <= 3.4e-7 and row sums within
# 1.3e-6 in <= 1.0 s on 1 thread and <= 0.55 s wall on 2; memory <= the matrix + 20 %.
# Usage: bash bench/run_view3d.sh [path/to/cellrad]   (default build/app/cellrad)
#   VIEW3D=path/to/view3d (default /work/scratch/view3d/view3d; build it from
#   github.com/JakeOShannessy/view3d, outside this repository), SIZES="10 30" to choose the splits.
# Writes bench/results/view3d.txt (the raw table printed). In CI (CI set) it skips: it is a bench.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -n "${CI:-}" ]]; then
  echo "bench/run_view3d.sh: skipped in CI (a benchmark needing a View3D build)"
  exit 0
fi
CELLRAD=${1:-build/app/cellrad}
VIEW3D=${VIEW3D:-/work/scratch/view3d/view3d}
SIZES=${SIZES:-"10 30"}
if [[ ! -x "$VIEW3D" ]]; then
  echo "bench/run_view3d.sh: View3D not found at '$VIEW3D' (set VIEW3D=path/to/view3d; build it from" \
       "github.com/JakeOShannessy/view3d outside this repository)" >&2
  exit 1
fi
if [[ ! -x "$CELLRAD" ]]; then
  echo "bench/run_view3d.sh: cellrad not found at '$CELLRAD'" >&2
  exit 1
fi
OUT=bench/results/view3d.txt
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
PY=/usr/bin/python3
mkdir -p bench/results

# "user sys wall maxrss_kib" of a command from /usr/bin/time -v (its own output to $WORK/log).
timed() {
  local tag=$1; shift
  /usr/bin/time -v "$@" >"$WORK/$tag.log" 2>"$WORK/$tag.time" || { cat "$WORK/$tag.log" "$WORK/$tag.time" >&2; exit 1; }
  $PY - "$WORK/$tag.time" <<'PYEOF'
import re, sys
t = open(sys.argv[1]).read()
g = lambda k: re.search(re.escape(k) + r":\s*(\S+)", t).group(1)
w = g("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":")
wall = sum(float(x) * 60 ** i for i, x in enumerate(reversed(w)))
print(g("User time (seconds)"), g("System time (seconds)"), wall, g("Maximum resident set size (kbytes)"))
PYEOF
}

{
echo "# bench/run_view3d.sh, $(date -u +%Y-%m-%dT%H:%MZ), $(git rev-parse --short HEAD), $(nproc) cores," \
     "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# View3D: $VIEW3D (eps 1e-6, encl 0); cellrad: $CELLRAD; reference: cellrad --ff-tol 1e-10"
echo "# cpu = user + sys seconds, wall seconds, rss = max resident MiB; errors vs the reference"
for N in $SIZES; do
  $PY - "$WORK" "$N" <<'PYEOF'
import sys
work, n = sys.argv[1], int(sys.argv[2])
# Unit cube, inward normals: each face's corners counter-clockwise seen from inside.
# face: origin and two edge directions (listed v, u: u x v points inwards)
faces = [((0, 0, 0), (0, 1, 0), (1, 0, 0)),  # z = 0, normal +z
         ((0, 0, 1), (1, 0, 0), (0, 1, 0)),  # z = 1, normal -z
         ((0, 0, 0), (1, 0, 0), (0, 0, 1)),  # y = 0, normal +y
         ((0, 1, 0), (0, 0, 1), (1, 0, 0)),  # y = 1, normal -y
         ((0, 0, 0), (0, 0, 1), (0, 1, 0)),  # x = 0, normal +x
         ((1, 0, 0), (0, 1, 0), (0, 0, 1))]  # x = 1, normal -x
verts, quads = [], []
for o, v, u in faces:  # (listed v, u): u x v inward
    for a in range(n):
        for b in range(n):
            q = []
            for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                s, t = (a + da) / n, (b + db) / n
                verts.append(tuple(o[k] + s * u[k] + t * v[k] for k in range(3)))
                q.append(len(verts))
            quads.append(q)
with open(f"{work}/cube{n}.obj", "w") as f:
    f.write("".join("v %.17g %.17g %.17g\n" % p for p in verts))
    f.write("".join("f %d %d %d %d\n" % tuple(q) for q in quads))
with open(f"{work}/cube{n}.vs3", "w") as f:
    f.write(f"T unit cube, inward normals, faces split {n} x {n}\n")
    f.write("C encl=0 list=0 eps=1.0e-6 out=1\nF 3\n")
    f.write("".join("V %d %.17g %.17g %.17g\n" % ((i + 1,) + p) for i, p in enumerate(verts)))
    f.write("".join("S %d %d %d %d %d 0 0 0.90 s%d\n" % ((i + 1,) + tuple(q) + (i + 1,)) for i, q in enumerate(quads)))
    f.write("End of data\n")
PYEOF
  C="$WORK/cube$N"
  read -r v_u v_s v_w v_r < <(cd "$WORK" && timed "v3d$N" "$VIEW3D" "$C.vs3" "$C.v3d")
  read -r r_u r_s r_w r_r < <(timed "ref$N" "$CELLRAD" viewfactors "$C.obj" --ff-tol 1e-10 --threads 2 --dense -o "$C.ref.npy" -q)
  read -r d_u d_s d_w d_r < <(timed "d1_$N" "$CELLRAD" viewfactors "$C.obj" --threads 1 --dense -o "$C.d1.npy" -q)
  read -r a_u a_s a_w a_r < <(timed "t1_$N" "$CELLRAD" viewfactors "$C.obj" --ff-abs-tol 1e-7 --threads 1 --dense -o "$C.t1.npy" -q)
  read -r g_u g_s g_w g_r < <(timed "g1_$N" "$CELLRAD" viewfactors "$C.obj" --ff-abs-tol 3e-7 --threads 1 --dense -o "$C.g1.npy" -q)
  read -r b_u b_s b_w b_r < <(timed "t2_$N" "$CELLRAD" viewfactors "$C.obj" --ff-abs-tol 3e-7 --threads 2 --dense -o "$C.t2.npy" -q)
  read -r f_u f_s f_w f_r < <(timed "f1_$N" "$CELLRAD" viewfactors "$C.obj" --ff-abs-tol 1e-6 --threads 1 --dense -o "$C.f1.npy" -q)
  read -r c_u c_s c_w c_r < <(timed "e9_$N" "$CELLRAD" viewfactors "$C.obj" --ff-tol 1e-9 --threads 1 --dense -o "$C.e9.npy" -q)
  same=$(cmp -s "$C.g1.npy" "$C.t2.npy" && echo "byte-identical" || echo "DIFFERENT")
  $PY - "$C" "$N" "$same" "$v_u $v_s $v_w $v_r" "$d_u $d_s $d_w $d_r" "$a_u $a_s $a_w $a_r" "$g_u $g_s $g_w $g_r" "$b_u $b_s $b_w $b_r" \
      "$f_u $f_s $f_w $f_r" "$c_u $c_s $c_w $c_r" "$r_u $r_s $r_w $r_r" <<'PYEOF'
import array, json, struct, sys
C, n, same = sys.argv[1], int(sys.argv[2]), sys.argv[3]
runs = [list(map(float, a.split())) for a in sys.argv[4:12]]
N = 6 * n * n
def npy(path):  # a cellrad --dense .npy: float64 F, row-major
    b = open(path, "rb").read()
    hl = struct.unpack("<H", b[8:10])[0]
    a = array.array("d"); a.frombytes(b[10 + hl:10 + hl + 8 * N * N]); return a
def v3d(path):  # View3D out=1: 32-byte header, N float areas, N x N float F (row i: F_ij), N emissivities
    b = open(path, "rb").read()
    a = array.array("f"); a.frombytes(b[32 + 4 * N:32 + 4 * N + 4 * N * N]); return a
ref = npy(C + ".ref.npy")
def errors(m):
    e = max(abs(x - y) for x, y in zip(m, ref))
    rs = max(abs(sum(m[i * N:(i + 1) * N]) - 1) for i in range(N))
    return e, rs
rep = json.load(open(C + ".ref.json"))
ref_rs = max(abs(sum(ref[i * N:(i + 1) * N]) - 1) for i in range(N))
matrix_mib = 8 * N * N / 2**20
print(f"cube {n}x{n}: {N} surfaces, {N * N} entries (one float64 matrix {matrix_mib:.0f} MiB); "
      f"reference |row sum - 1| max {ref_rs:.1e}, its estimate max {rep.get('error_estimate_max', float('nan')):.1e}")
print(f"  {'run':42s} {'cpu s':>7s} {'wall s':>7s} {'rss MiB':>8s} {'entry err':>9s} {'row err':>9s} {'cpu/View3D':>10s}")
names = ["View3D eps 1e-6, 1 thread", "cellrad default (--ff-tol 1e-6), 1 thread", "cellrad --ff-abs-tol 1e-7, 1 thread",
         "cellrad --ff-abs-tol 3e-7, 1 thread", "cellrad --ff-abs-tol 3e-7, 2 threads", "cellrad --ff-abs-tol 1e-6, 1 thread",
         "cellrad --ff-tol 1e-9, 1 thread", "cellrad --ff-tol 1e-10 (reference)"]
mats = [v3d(C + ".v3d"), npy(C + ".d1.npy"), npy(C + ".t1.npy"), npy(C + ".g1.npy"), None, npy(C + ".f1.npy"),
        npy(C + ".e9.npy"), None]
v_cpu = runs[0][0] + runs[0][1]
for k, (name, r) in enumerate(zip(names, runs)):
    cpu = r[0] + r[1]
    if k == 4:
        e, rs = errors(mats[3]); extra = f"  (matrix {same} to 1 thread's)"
    elif k == 7:
        e, rs = 0.0, ref_rs; extra = ""
    else:
        e, rs = errors(mats[k]); extra = ""
    print(f"  {name:42s} {cpu:7.2f} {r[2]:7.2f} {r[3] / 1024:8.0f} {e:9.1e} {rs:9.1e} {cpu / v_cpu:10.2f}{extra}")
PYEOF
done
echo "# load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
} | tee "$OUT"
