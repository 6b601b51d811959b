#!/usr/bin/env python3
# Scenes for the exact-shadow error bound (docs/viewfactors.md, "Round 5: penumbra bound"):
#   rotated N out.obj: two unit squares 1 apart split N x N, a 0.5 x 0.5 occluder at z = 0.43 turned 0.35 rad
#   boxes K SEED out.obj: a unit room (faces split K x K, inward) with two random boxes (one on the floor)
import math, random, sys
if sys.argv[1] == "rotated":
    sys.argv = [sys.argv[0]] + sys.argv[2:]
    n, out = int(sys.argv[1]), sys.argv[2]
    V, F = [], []
    def poly(pts):
        b = len(V); V.extend(pts); F.append([b + i + 1 for i in range(len(pts))])
    for up in (True, False):
        for i in range(n):
            for j in range(n):
                x0, y0, x1, y1, z = i / n, j / n, (i + 1) / n, (j + 1) / n, 0.0 if up else 1.0
                pts = [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]
                poly(pts if up else pts[::-1])
    a, c, s = 0.25, math.cos(0.35), math.sin(0.35)
    q = [(0.47 + c * x - s * y, 0.52 + s * x + c * y, 0.43) for x, y in [(-a, -a), (a, -a), (a, a), (-a, a)]]
    poly(q); poly(q[::-1])
    open(out, "w").write("".join("v %.17g %.17g %.17g\n" % v for v in V) + "".join("f " + " ".join(map(str, f)) + "\n" for f in F))
else:
    sys.argv = [sys.argv[0]] + sys.argv[2:]
    import math, random
    k, seed, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    rnd = random.Random(seed)
    V, F = [], []
    def poly(pts):
        base = len(V)
        V.extend(pts)
        F.append([base + i + 1 for i in range(len(pts))])
    def grid(o, u, w):  # face o + s u + t w, s,t in [0,1], split k x k, normal u x w
        for i in range(k):
            for j in range(k):
                p = lambda s, t: tuple(o[a] + s * u[a] + t * w[a] for a in range(3))
                poly([p(i / k, j / k), p((i + 1) / k, j / k), p((i + 1) / k, (j + 1) / k), p(i / k, (j + 1) / k)])
    grid((0, 0, 0), (1, 0, 0), (0, 1, 0))
    grid((0, 0, 1), (0, 1, 0), (1, 0, 0))
    grid((0, 0, 0), (0, 0, 1), (1, 0, 0))      # y=0 wall, normal (0,0,1)x(1,0,0) = (0,1,0)
    grid((0, 1, 0), (1, 0, 0), (0, 0, 1))      # y=1, normal (1,0,0)x(0,0,1) = (0,-1,0)
    grid((0, 0, 0), (0, 1, 0), (0, 0, 1))      # x=0, normal (0,1,0)x(0,0,1) = (1,0,0)
    grid((1, 0, 0), (0, 0, 1), (0, 1, 0))      # x=1, normal (0,0,1)x(0,1,0) = (-1,0,0)
    def box(cx, cy, z0, sx, sy, sz, ang):
        c, s = math.cos(ang), math.sin(ang)
        def P(x, y, z):
            return (cx + c * x - s * y, cy + s * x + c * y, z0 + z)
        hx, hy = sx / 2, sy / 2
        b = [P(-hx, -hy, 0), P(hx, -hy, 0), P(hx, hy, 0), P(-hx, hy, 0)]
        t = [P(-hx, -hy, sz), P(hx, -hy, sz), P(hx, hy, sz), P(-hx, hy, sz)]
        poly([b[0], b[3], b[2], b[1]])  # bottom, outward -z
        poly(t)                          # top, +z
        for i in range(4):
            j = (i + 1) % 4
            poly([b[i], b[j], t[j], t[i]])
    box(0.35 + 0.1 * rnd.random(), 0.35 + 0.1 * rnd.random(), 0.0, 0.2 + 0.1 * rnd.random(), 0.15 + 0.1 * rnd.random(), 0.3 + 0.2 * rnd.random(), rnd.random())
    box(0.65 + 0.1 * rnd.random(), 0.6 + 0.1 * rnd.random(), 0.4 + 0.1 * rnd.random(), 0.15 + 0.1 * rnd.random(), 0.15 + 0.1 * rnd.random(), 0.1 + 0.1 * rnd.random(), rnd.random())
    with open(out, "w") as f:
        for v in V: f.write("v %.17g %.17g %.17g\n" % v)
        for p in F: f.write("f " + " ".join(map(str, p)) + "\n")
