#!/usr/bin/env python3
"""Writes a multi-room building (OBJ + MTL): floors x rooms per axis, doors, windows, furniture, lamps.

    python3 scripts/make_building.py --out data/building_3x3.obj --rooms 3x3
    python3 scripts/make_building.py --out /tmp/b.obj --floors 2 --rooms 8x8 --furniture 0.15 --seed 7

Layout (metres, y up): room (f, i, k) has the interior [i(W+t), i(W+t)+W] x [f(H+t), f(H+t)+H] x
[k(D+t), k(D+t)+D], t the wall (and floor slab) thickness. The walls are closed slabs: only their
visible surfaces are written, each room a watertight inward-facing box, and a door is a real
opening through the slab (the hole in both wall faces, joined by its reveals: two jambs, the lintel
and the threshold), so every air volume is bounded by a closed surface and light goes from a room
to its neighbour only through a door. The slab's inside is never seen and is not written. Windows
(--windows, default 0: the building is closed) are openings in the exterior walls with reveals out
to the facade; their light leaves the scene. One lamp (--lamp-size, cut into the ceiling) per room.
Furniture: tables and boxes at --furniture items per m² of floor, placed at random (seeded) away
from the walls, the doors and each other; faces on the floor are left out.

The bounding box spans the rooms' interiors, so a grid of rooms-per-axis cells (cellrad's
`--grid NXxFLOORSxNZ`) puts every cell plane inside a wall or floor slab: one cell per room.

Groups: `room_F_I_K` (its floor, ceiling, walls, lamp and furniture), `door_...` (a door's reveals),
`window_...`. The file stays small (coarse polygons); the patch count comes from cellrad's meshing
at `--patch-size` (printed, counted with make_scenes.py's rule). Deterministic: the same arguments
give byte-identical files. Python 3 standard library only.
"""
import argparse
import pathlib
import random
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from make_scenes import AXIS, Scene, count_patches, rect_minus_holes, table, write_mtl, write_obj  # noqa: E402

MATS = [
    ("wall", (0.75, 0.74, 0.70), None),
    ("ceiling", (0.80, 0.80, 0.80), None),
    ("floor_wood", (0.45, 0.32, 0.20), None),
    ("reveal", (0.70, 0.70, 0.68), None),
    ("light", (0.80, 0.80, 0.80), (60.0, 57.0, 50.0)),
    ("wood", (0.55, 0.40, 0.25), None),
    ("box_grey", (0.50, 0.50, 0.52), None),
]


def pair(text, n, what):
    try:
        vals = [float(x) for x in text.lower().split("x")]
    except ValueError:
        vals = []
    if len(vals) != n or not all(v > 0 for v in vals):
        raise SystemExit(f"make_building.py: {what} must be {n} positive numbers joined by 'x', got '{text}'")
    return vals


def wall_face(s, group, axis, c, u0, u1, v0, v1, normal, holes, mat="wall"):
    """The face of a wall slab in the plane coordinate[axis] = c, (u, v) the other two axes in
    cyclic order, minus `holes` [(u0, u1, v0, v1)]."""
    for (a0, a1, b0, b1) in rect_minus_holes(u0, u1, v0, v1, holes):
        s.rect(group, mat, axis, c, a0, a1, b0, b1, normal)


def opening(s, group, axis, c0, c1, u0, u1, v0, v1):
    """The reveals of an opening through a slab between the planes coordinate[axis] = c0 < c1,
    spanning [u0, u1] x [v0, v1] in the cyclic other axes: four faces facing the opening's inside."""
    u, v = (axis + 1) % 3, (axis + 2) % 3
    def face(on, at, a0, a1, b0, b1, normal):
        # A face in the plane coordinate[on] = at, spanning [a0, a1] (axis `axis`) x [b0, b1].
        other = 3 - axis - on
        lo = [0.0, 0.0, 0.0]
        hi = [0.0, 0.0, 0.0]
        lo[axis], hi[axis] = a0, a1
        lo[other], hi[other] = b0, b1
        pu, pv = (on + 1) % 3, (on + 2) % 3
        s.rect(group, "reveal", on, at, lo[pu], hi[pu], lo[pv], hi[pv], normal)
    unit = lambda ax, sgn: tuple(float(sgn) if i == ax else 0.0 for i in range(3))
    face(u, u0, c0, c1, v0, v1, unit(u, +1))
    face(u, u1, c0, c1, v0, v1, unit(u, -1))
    face(v, v0, c0, c1, u0, u1, unit(v, +1))
    face(v, v1, c0, c1, u0, u1, unit(v, -1))


def spaced(lo, hi, n, width):
    """n openings of `width` evenly spaced along [lo, hi]: their (start, end)."""
    if n == 0:
        return []
    step = (hi - lo) / n
    return [(lo + (j + 0.5) * step - width / 2, lo + (j + 0.5) * step + width / 2) for j in range(n)]


def build(a):
    W, H, D = a.room
    t = a.wall
    nx, nz = a.rooms
    dw, dh = a.door
    ww, wh = a.window
    if a.doors * (dw + 0.2) > min(W, D) or dh >= H:
        raise SystemExit(f"make_building.py: {a.doors} doors of {dw} x {dh} m do not fit a {W} x {H} x {D} m room")
    if a.windows and (a.windows * (ww + 0.2) > min(W, D) or a.sill + wh >= H):
        raise SystemExit(f"make_building.py: {a.windows} windows of {ww} x {wh} m do not fit the walls")
    lw, ld = a.lamp
    if lw >= W or ld >= D:
        raise SystemExit(f"make_building.py: a {lw} x {ld} m lamp does not fit a {W} x {D} m ceiling")
    rng = random.Random(a.seed)
    s = Scene()
    X = lambda i: i * (W + t)
    Y = lambda f: f * (H + t)
    Z = lambda k: k * (D + t)
    for f in range(a.floors):
        y0 = Y(f)
        for k in range(nz):
            for i in range(nx):
                g = f"room_{f}_{i}_{k}"
                x0, z0 = X(i), Z(k)
                x1, z1 = x0 + W, z0 + D
                s.rect(g, "floor_wood", 1, y0, z0, z1, x0, x1, AXIS["+y"])
                lx0, lz0 = x0 + (W - lw) / 2, z0 + (D - ld) / 2
                lamp = (lz0, lz0 + ld, lx0, lx0 + lw)  # ceiling plane: u = z, v = x
                wall_face(s, g, 1, y0 + H, z0, z1, x0, x1, AXIS["-y"], [lamp], mat="ceiling")
                if a.lit == "all" or (f, i, k) == (0, 0, 0):
                    s.rect(g, "light", 1, y0 + H, *lamp, AXIS["-y"])
                else:
                    s.rect(g, "ceiling", 1, y0 + H, *lamp, AXIS["-y"])
                doors_x = [(y0, y0 + dh, p0, p1) for (p0, p1) in spaced(z0, z1, a.doors, dw)]  # x walls: u = y, v = z
                doors_z = [(p0, p1, y0, y0 + dh) for (p0, p1) in spaced(x0, x1, a.doors, dw)]  # z walls: u = x, v = y
                win_x = [(y0 + a.sill, y0 + a.sill + wh, p0, p1) for (p0, p1) in spaced(z0, z1, a.windows, ww)] if a.windows else []
                win_z = [(p0, p1, y0 + a.sill, y0 + a.sill + wh) for (p0, p1) in spaced(x0, x1, a.windows, ww)] if a.windows else []
                wall_face(s, g, 0, x0, y0, y0 + H, z0, z1, AXIS["+x"], doors_x if i > 0 else win_x)
                wall_face(s, g, 0, x1, y0, y0 + H, z0, z1, AXIS["-x"], doors_x if i < nx - 1 else win_x)
                wall_face(s, g, 2, z0, x0, x1, y0, y0 + H, AXIS["+z"], doors_z if k > 0 else win_z)
                wall_face(s, g, 2, z1, x0, x1, y0, y0 + H, AXIS["-z"], doors_z if k < nz - 1 else win_z)
                # Openings through the slab on this room's +x and +z sides (doors) and exterior windows.
                if i < nx - 1:
                    for j, (u0, u1, v0, v1) in enumerate(doors_x):
                        opening(s, f"door_{f}_{i}_{k}_x{j}", 0, x1, x1 + t, u0, u1, v0, v1)
                if k < nz - 1:
                    for j, (u0, u1, v0, v1) in enumerate(doors_z):
                        opening(s, f"door_{f}_{i}_{k}_z{j}", 2, z1, z1 + t, u0, u1, v0, v1)
                for j, (u0, u1, v0, v1) in enumerate(win_x):
                    if i == 0:
                        opening(s, f"window_{f}_{i}_{k}_xlo{j}", 0, x0 - t, x0, u0, u1, v0, v1)
                    if i == nx - 1:
                        opening(s, f"window_{f}_{i}_{k}_xhi{j}", 0, x1, x1 + t, u0, u1, v0, v1)
                for j, (u0, u1, v0, v1) in enumerate(win_z):
                    if k == 0:
                        opening(s, f"window_{f}_{i}_{k}_zlo{j}", 2, z0 - t, z0, u0, u1, v0, v1)
                    if k == nz - 1:
                        opening(s, f"window_{f}_{i}_{k}_zhi{j}", 2, z1, z1 + t, u0, u1, v0, v1)
                furnish(s, g, rng, a, x0, x1, y0, z0, z1, doors_x, doors_z)
    return s


def furnish(s, g, rng, a, x0, x1, y0, z0, z1, doors_x, doors_z):
    """Tables and boxes at a.furniture per m² (the fraction drawn at random), footprints 0.3 m
    from the walls and 1.2 m clear of every door's axis, not overlapping (touching is fine)."""
    area = (x1 - x0) * (z1 - z0)
    want = int(a.furniture * area + rng.random())
    margin, clear = 0.3, 1.2
    keep_out = []  # (xa, xb, za, zb)
    for (_, _, p0, p1) in doors_x:
        keep_out += [(x0 - 1, x0 + clear, p0 - 0.2, p1 + 0.2), (x1 - clear, x1 + 1, p0 - 0.2, p1 + 0.2)]
    for (p0, p1, _, _) in doors_z:
        keep_out += [(p0 - 0.2, p1 + 0.2, z0 - 1, z0 + clear), (p0 - 0.2, p1 + 0.2, z1 - clear, z1 + 1)]
    overlaps = lambda r, q: r[0] < q[1] and q[0] < r[1] and r[2] < q[3] and q[2] < r[3]
    placed = 0
    for _ in range(40 * want):
        if placed == want:
            break
        is_table = rng.random() < 0.5
        w = rng.uniform(0.8, 1.6) if is_table else rng.uniform(0.3, 1.0)
        d = rng.uniform(0.6, 1.0) if is_table else rng.uniform(0.3, 1.0)
        if x1 - x0 - 2 * margin < w or z1 - z0 - 2 * margin < d:
            continue
        x = round(rng.uniform(x0 + margin, x1 - margin - w), 2)
        z = round(rng.uniform(z0 + margin, z1 - margin - d), 2)
        r = (x, x + w, z, z + d)
        if any(overlaps(r, q) for q in keep_out):
            continue
        keep_out.append(r)
        if is_table:
            table_at(s, g, x, y0, z, w, d)
        else:
            h = rng.uniform(0.3, 1.2)
            s.box(g, "box_grey", (x, y0, z), (x + w, y0 + h, z + d))
        placed += 1


def table_at(s, g, x, y0, z, w, d):
    """make_scenes.table lifted to the floor at height y0."""
    sub = Scene()
    table(sub, g, "wood", x, z, w, d, 0.75)
    for grp, mat, pts in sub.faces:
        s.faces.append((grp, mat, [(p[0], p[1] + y0, p[2]) for p in pts]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="OBJ path (the MTL is written beside it, same stem)")
    ap.add_argument("--floors", type=int, default=1, help="storeys (default %(default)s)")
    ap.add_argument("--rooms", default="4x4", help="rooms per floor along x and z (default %(default)s)")
    ap.add_argument("--room-size", default="4x3x4", help="room interior W x H x D, m (default %(default)s)")
    ap.add_argument("--wall", type=float, default=0.2, help="wall and floor slab thickness, m (default %(default)s)")
    ap.add_argument("--doors", type=int, default=1, help="doors per interior wall (default %(default)s)")
    ap.add_argument("--door-size", default="1x2", help="door width x height, m (default %(default)s)")
    ap.add_argument("--windows", type=int, default=0, help="open windows per exterior wall (default 0: closed building)")
    ap.add_argument("--window-size", default="1.2x1.2", help="window width x height, m (default %(default)s)")
    ap.add_argument("--sill", type=float, default=0.9, help="window sill height, m (default %(default)s)")
    ap.add_argument("--furniture", type=float, default=0.1, help="tables and boxes per m² of floor (default %(default)s)")
    ap.add_argument("--lamp-size", default="1x0.5", help="ceiling lamp W x D, m (default %(default)s)")
    ap.add_argument("--lit", choices=("all", "first"), default="all", help="lamps on in every room or only room_0_0_0")
    ap.add_argument("--seed", type=int, default=1, help="furniture placement seed (default %(default)s)")
    ap.add_argument("--patch-size", type=float, default=0.25, help="patch size the printed count is for, m (default %(default)s)")
    a = ap.parse_args()
    a.rooms = pair(a.rooms, 2, "--rooms")
    if any(v != int(v) for v in a.rooms):
        raise SystemExit(f"make_building.py: --rooms must be two whole numbers joined by 'x', got '{'x'.join(map(str, a.rooms))}'")
    a.rooms = [int(v) for v in a.rooms]
    a.room = pair(a.room_size, 3, "--room-size")
    a.door = pair(a.door_size, 2, "--door-size")
    a.window = pair(a.window_size, 2, "--window-size")
    a.lamp = pair(a.lamp_size, 2, "--lamp-size")
    if a.floors < 1 or a.doors < 0 or a.windows < 0 or a.wall <= 0 or a.furniture < 0 or a.patch_size <= 0:
        raise SystemExit("make_building.py: --floors >= 1, --doors/--windows >= 0, --wall/--patch-size > 0, --furniture >= 0")
    s = build(a)
    out = pathlib.Path(a.out)
    if out.suffix != ".obj" or not out.parent.is_dir():
        raise SystemExit(f"make_building.py: --out must be a .obj path in an existing folder, got '{a.out}'")
    n, _ = count_patches(s.faces, L=a.patch_size)
    cmd = "scripts/make_building.py " + " ".join(sys.argv[1:])
    header = [f"generated by {cmd}",
              f"{a.floors} floor(s) x {a.rooms[0]} x {a.rooms[1]} rooms of {a.room_size} m, walls {a.wall} m, "
              f"{a.doors} door(s) per interior wall, {a.windows} window(s) per exterior wall",
              f"{len(s.faces)} faces; about {n} patches at --patch-size {a.patch_size}; "
              f"one cell per room: --grid {a.rooms[0]}x{a.floors}x{a.rooms[1]}"]
    tmp_obj, tmp_mtl = out.with_suffix(".obj.tmp"), out.with_suffix(".mtl.tmp")
    try:  # both files complete before either replaces an old one; a failure leaves the old ones
        write_mtl(tmp_mtl, header[:1], MATS)
        write_obj(tmp_obj, out.with_suffix(".mtl").name, header, s.faces)
        tmp_mtl.replace(out.with_suffix(".mtl"))
        tmp_obj.replace(out)
    except OSError as e:
        tmp_mtl.unlink(missing_ok=True)
        tmp_obj.unlink(missing_ok=True)
        raise SystemExit(f"make_building.py: cannot write {out}: {e.strerror or e}")
    print(f"{out}: {header[2]}")


if __name__ == "__main__":
    main()
