#!/usr/bin/env python3
"""The full-resolution Stanford bunny closed by a floor, for `cellrad viewfactors` as a sparse
matrix (issue 13's 69 k-face benchmark, bench/run_sparse.sh).

    scripts/make_full_bunny.py OUT.obj [--bunny PATH] [--decimate N]

The bunny of Debian's glmark2-data (/usr/share/glmark2/models/bunny.obj, 69 666 triangles,
closed) scaled to 0.6 m tall (y up), its lowest point on a 1.2 m x 1.2 m floor square at y = 0
(one face, normal +y), coordinates rounded to 10 um; triangles that rounding makes degenerate
or needle-thin are dropped (make_scenes.tri_ok). Groups `bunny` and `floor`. --decimate N:
quadric edge collapse to about N bunny triangles first (make_scenes.decimate), for a smaller run.
"""
import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import make_scenes as ms  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("--bunny", default=ms.DEFAULT_BUNNY)
    ap.add_argument("--decimate", type=int, default=0, help="about this many bunny triangles (0: all)")
    a = ap.parse_args()
    if not pathlib.Path(a.bunny).is_file():
        sys.exit(f"{a.bunny}: not found (apt-get install glmark2-data, or pass --bunny PATH)")
    vs, tris = ms.read_obj_triangles(a.bunny)
    y0, y1 = min(p[1] for p in vs), max(p[1] for p in vs)
    sc = ms.BUNNY_HEIGHT / (y1 - y0)
    vs = [tuple(x * sc for x in p) for p in vs]
    if a.decimate > 0:
        out = ms.decimate(vs, tris, a.decimate, 1e9)
    else:
        out = [tuple(vs[i] for i in t) for t in tris]
    pts = [p for t in out for p in t]
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    cx, cz = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[2] + hi[2])
    tr = lambda p: (round(p[0] - cx, 5) + 0.0, round(p[1] - lo[1], 5) + 0.0, round(p[2] - cz, 5) + 0.0)
    kept = [t for t in (tuple(tr(p) for p in t) for t in out) if ms.tri_ok(t, 1e-12)]
    # Outward normals (the floor sees the bunny's underside): the signed volume must be positive.
    vol = sum(ms.dot(t[0], ms.cross(t[1], t[2])) for t in kept) / 6
    if vol < 0:
        kept = [(t[0], t[2], t[1]) for t in kept]
    index, verts = {}, []

    def vid(p):
        if p not in index:
            index[p] = len(verts) + 1
            verts.append(p)
        return index[p]

    faces = [[vid(p) for p in t] for t in kept]
    h = 0.6
    floor = [vid(p) for p in ((-h, 0.0, -h), (-h, 0.0, h), (h, 0.0, h), (h, 0.0, -h))]  # normal +y
    with open(a.out, "w") as f:
        f.write(f"# Stanford bunny ({len(tris)} -> {len(kept)} triangles, glmark2-data) on a floor; "
                f"scripts/make_full_bunny.py{' --decimate %d' % a.decimate if a.decimate else ''}\n")
        f.write("".join("v %.5f %.5f %.5f\n" % p for p in verts))
        f.write("g bunny\n" + "".join("f %d %d %d\n" % tuple(q) for q in faces))
        f.write("g floor\nf %d %d %d %d\n" % tuple(floor))
    print(f"{a.out}: {len(kept)} bunny triangles (of {len(tris)}), 1 floor face, volume {abs(vol):.4g} m^3")


if __name__ == "__main__":
    main()
