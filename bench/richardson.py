#!/usr/bin/env python3
"""Richardson extrapolation of per-group absorbed power from three uniform meshes (h, h/2, h/4).

usage: richardson.py COARSE.csv MEDIUM.csv FINE.csv [OUT.csv]

Each input is a solve's --faces-output CSV (the same scene, --shadows exact, a tight tolerance;
patch sizes h, h/2, h/4). Per group (band mean absorbed_W): the observed order
p = log2(|P_h - P_h/2| / |P_h/2 - P_h/4|) and the extrapolation P* = P_h/4 + (P_h/4 - P_h/2) / (2^p - 1).
Where the three are not monotone (the differences change sign) or p falls outside [0.5, 4], the
extrapolation is not stable and the group is extrapolated with the median order of the stable
groups (said in the `note` column). The reference's own uncertainty per group, relative to P*:
  fine_diff  = |P* - P_h/4| / P*   (what extrapolating changed)
  order_diff = |P*(p) - P*(p ± 1)| / P*, the larger (how much the order matters)
Prints a table; OUT.csv (written whole, then renamed) holds rows kind=group,name,absorbed_W for
group_error.py.
"""
import csv
import math
import os
import statistics
import sys

from group_error import groups  # beside this script


def extrapolate(fine, medium, p):
    return fine + (fine - medium) / (2.0 ** p - 1.0)


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__.strip().splitlines()[2])
    c, m, f = (groups(p) for p in sys.argv[1:4])
    names = [n for n in f if n in c and n in m and f[n] > 0]
    orders = {}
    for n in names:
        d1, d2 = c[n] - m[n], m[n] - f[n]
        if d1 != 0 and d2 != 0 and (d1 > 0) == (d2 > 0):
            p = math.log2(abs(d1) / abs(d2))
            if 0.5 <= p <= 4:
                orders[n] = p
    fallback = statistics.median(orders.values()) if orders else 1.0
    rows = []
    print(f"# median stable order {fallback:.3f} over {len(orders)} of {len(names)} groups")
    print(f"{'group':<14} {'P_h':>12} {'P_h/2':>12} {'P_h/4':>12} {'order':>7} {'P*':>12} {'fine_diff':>10} {'order_diff':>10} note")
    worst_fine = worst_order = 0.0
    for n in names:
        p = orders.get(n, fallback)
        note = "" if n in orders else "unstable: median order"
        x = extrapolate(f[n], m[n], p)
        fd = abs(x - f[n]) / x
        od = max(abs(extrapolate(f[n], m[n], q) - x) for q in (max(p - 1, 0.5), p + 1)) / x
        worst_fine, worst_order = max(worst_fine, fd), max(worst_order, od)
        rows.append((n, x))
        print(f"{n:<14} {c[n]:12.6g} {m[n]:12.6g} {f[n]:12.6g} {p:7.3f} {x:12.6g} {fd:10.3g} {od:10.3g} {note}")
    print(f"# worst fine_diff {worst_fine:.3g}, worst order_diff {worst_order:.3g}")
    if len(sys.argv) == 5:
        out = sys.argv[4]
        tmp = out + ".tmp"
        with open(tmp, "w", newline="") as h:
            w = csv.writer(h)
            w.writerow(["kind", "name", "absorbed_W"])
            for n, x in rows:
                w.writerow(["group", n, repr(x)])
        os.replace(tmp, out)


if __name__ == "__main__":
    main()
