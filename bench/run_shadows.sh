#!/usr/bin/env bash
# Exact shadows against ray shadows (issue 12's benchmarks), one thread, every measurement in
# this one run:
#   solve        cornell_box and largeroom_model at their default patch size: `solve --shadows
#                ray` and `--shadows exact`, the solve time of each (cellrad's own report) and
#                their ratio, and each process's user time (/usr/bin/time: load moves it less) and
#                that ratio (goals: <= 2x on the Cornell box, <= 3x on largeroom_model), and the
#                exact run's pairs per outcome, time per outcome (thread-seconds) and the pairs its
#                empty shafts settled with no visibility work (next to the ray run's ray count).
#   viewfactors  two unit squares 1 apart split 20 x 20 with a centred 0.5 x 0.5 double-sided
#                occluder midway (generated here): `viewfactors --shadows exact` time (goal <= 1 s),
#                and process user time, its largest error estimate per factor and its true largest
#                entry error against the same at --ff-tol 1e-10 (goal <= 1e-8), the plate-to-plate total
#                against the closed form 0.0995062946, and the sampled run's time for reference.
# Usage: bash bench/run_shadows.sh [path/to/cellrad]   (default build/app/cellrad)
# Writes bench/results/shadows.txt (the table printed).
set -euo pipefail
cd "$(dirname "$0")/.."
CELLRAD=${1:-build/app/cellrad}
OUT=bench/results/shadows.txt
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
PY=/usr/bin/python3

{
echo "# bench/run_shadows.sh, $(date -u +%Y-%m-%dT%H:%MZ), $(git rev-parse --short HEAD), 1 thread"
echo "# wall seconds from cellrad's reports (the machine may be shared: compare within one run); load average at the start: $(cut -d' ' -f1-3 /proc/loadavg)"
for scene in cornell_box largeroom_model; do
  for mode in ray exact; do
    /usr/bin/time -f %U -o "$WORK/${scene}_$mode.user" \
      "$CELLRAD" solve "data/$scene.obj" --threads 1 --shadows "$mode" -o "$WORK/${scene}_$mode.vtp" -q
  done
  $PY - "$WORK/${scene}_ray.json" "$WORK/${scene}_exact.json" "$scene" <<'EOF'
import json, sys
ray, exact = (json.load(open(p)) for p in sys.argv[1:3])
scene = sys.argv[3]
ur, ue = (float(open(p[:-5] + ".user").read().split()[-1]) for p in sys.argv[1:3])
tr, te = ray["timings_s"]["solve"], exact["timings_s"]["solve"]
ss = exact["shadow_stats"]
t = ss["time_s"]
print(f"solve {scene}: {exact['patches']} patches; ray {tr:.3f} s, exact {te:.3f} s, ratio {te / tr:.1f}; "
      f"process user time ray {ur:.2f} s, exact {ue:.2f} s, ratio {ue / ur:.1f}")
print(f"  pairs   empty shaft {ss['pairs_empty_shaft']}, unoccluded {ss['pairs_unoccluded']}, "
      f"covered {ss['pairs_covered']}, partial {ss['pairs_partial']}; candidate occluders {ss['candidate_occluders']}")
print(f"  time    group shafts {t['group_shafts']:.3f} s; per pair: empty {t['empty_shaft']:.3f}, unoccluded "
      f"{t['unoccluded']:.3f}, covered {t['covered']:.3f}, partial {t['partial']:.3f} s")
rs = ray["solver_stats"]
print(f"  rays    ray run: {rs['rays']} rays cast for {rs['pairs_tested']} pairs ({rs['rays_reused']} answered by the "
      f"reverse pair's ray); exact run: 0 rays, {ss['pairs_empty_shaft']} of {exact['solver_stats']['pairs_tested']} "
      f"pairs with no visibility work at all (empty shafts)")
EOF
done

$PY - "$WORK" <<'EOF'
import sys
n, a, work = 20, 0.5, sys.argv[1]
o, v = ["mtllib plates.mtl", "usemtl light"], 0
def quad(x0, y0, x1, y1, z, up):
    global v
    pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] if up else [(x0, y1), (x1, y1), (x1, y0), (x0, y0)]
    o.extend("v %.17g %.17g %.17g" % (x, y, z) for x, y in pts)
    o.append("f %d %d %d %d" % (v + 1, v + 2, v + 3, v + 4)); v += 4
for up in (True, False):
    for i in range(n):
        for j in range(n): quad(i / n, j / n, (i + 1) / n, (j + 1) / n, 0.0 if up else 1.0, up)
h = a / 2
quad(0.5 - h, 0.5 - h, 0.5 + h, 0.5 + h, 0.5, True); quad(0.5 - h, 0.5 - h, 0.5 + h, 0.5 + h, 0.5, False)
open(f"{work}/plates20.obj", "w").write("\n".join(o) + "\n")
open(f"{work}/plates.mtl", "w").write("newmtl light\nKd 0 0 0\nKe 1 1 1\n")
EOF
for mode in exact sampled; do
  /usr/bin/time -f %U -o "$WORK/plates_$mode.user" \
    "$CELLRAD" viewfactors "$WORK/plates20.obj" --threads 1 --shadows "$mode" --dense -o "$WORK/plates_$mode.npy" -q
done
# The reference for the true per-entry error: the same at --ff-tol 1e-10.
"$CELLRAD" viewfactors "$WORK/plates20.obj" --threads 1 --shadows exact --ff-tol 1e-10 --dense -o "$WORK/plates_ref.npy" -q
$PY - "$WORK" <<'EOF'
import json, struct, sys
work = sys.argv[1]
N, P = 802, 400
def load(path):  # the dense F matrix (a .npy of float64)
    b = open(path, "rb").read()
    hl = struct.unpack("<H", b[8:10])[0]
    return struct.unpack("<%dd" % (N * N), b[10 + hl:10 + hl + 8 * N * N])
def total(m):  # sum of A_I F_IJ over I on the lower plate, J on the upper
    return sum(m[I * N + J] for I in range(P) for J in range(P, 2 * P)) / P, sum(m[I * N + J] == 0.0 for I in range(P) for J in range(P, 2 * P))
ref = load(f"{work}/plates_ref.npy")
for mode in ("exact", "sampled"):
    r = json.load(open(f"{work}/plates_{mode}.json"))
    m = load(f"{work}/plates_{mode}.npy")
    F, zeros = total(m)
    user = float(open(f"{work}/plates_{mode}.user").read().split()[-1])
    err = max(abs(a - b) for a, b in zip(m, ref))
    print(f"viewfactors plates 20x20 ({mode}): {r['timings_s']['viewfactors']:.3f} s (process user {user:.2f} s); "
          f"max error estimate per factor {r['error_estimate_max']:.2e}, true max entry error {err:.1e} (against --ff-tol 1e-10); "
          f"plate total {F:.10f} (closed form 0.0995062946, diff {F - 0.0995062946:+.1e}); "
          f"{zeros} of 160000 lower-to-upper entries exactly 0")
EOF
} | tee "$OUT"
