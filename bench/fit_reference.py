#!/usr/bin/env python3
"""Per-group fit P(h) = P* + C h^p over a ladder of meshes (issue 14, round 5 reference).

usage: fit_reference.py [--order P] [--out OUT.csv] K1:FILE1.csv K2:FILE2.csv ...

Each FILE is a group CSV (kind,name,absorbed_W) of one mesh solved without convergence error
(bench/receiver_rule's dense solves); K its divisions (h = 1/K of the scene diagonal). Per group a
least-squares fit of P* and C for each order p on a grid over [0.25, 3] (or the given --order),
keeping the p of the smallest residual. Prints per group P*, p, the fit's rms residual relative to
P*, and P* with p fixed at 1 (what the order changes). OUT.csv (written whole, then renamed) holds
kind=group,name,absorbed_W rows of the fitted P* for group_error.py.
"""
import math
import os
import sys

from group_error import groups  # beside this script


def fit(hs, ps, p):
    # P = a + c h^p: linear least squares in (a, c).
    xs = [h ** p for h in hs]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ps) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    c = sum((x - mx) * (y - my) for x, y in zip(xs, ps)) / sxx
    a = my - c * mx
    rms = math.sqrt(sum((a + c * x - y) ** 2 for x, y in zip(xs, ps)) / n)
    return a, c, rms


def main():
    args = sys.argv[1:]
    order, out = None, None
    while args and args[0].startswith("--"):
        if args[0] == "--order":
            order = float(args[1])
        elif args[0] == "--out":
            out = args[1]
        else:
            sys.exit(__doc__.strip().splitlines()[2])
        args = args[2:]
    if len(args) < 3:
        sys.exit(__doc__.strip().splitlines()[2])
    ladder = []
    for a in args:
        k, path = a.split(":", 1)
        ladder.append((1.0 / float(k), groups(path)))
    names = [n for n in ladder[-1][1] if all(n in g for _, g in ladder)]
    grid = [order] if order else [0.25 + 0.01 * i for i in range(276)]
    print(f"# {len(ladder)} meshes, K = " + ", ".join(a.split(':')[0] for a in args))
    print(f"{'group':<12} {'P*':>14} {'p':>6} {'rms/P*':>9} {'P*(p=1)':>14} {'d(p=1)/P*':>10}")
    rows = []
    for n in names:
        hs = [h for h, _ in ladder]
        ps = [g[n] for _, g in ladder]
        best = min((fit(hs, ps, p) + (p,) for p in grid), key=lambda t: t[2])
        a, c, rms, p = best
        a1 = fit(hs, ps, 1.0)[0]
        rows.append((n, a))
        print(f"{n:<12} {a:14.8g} {p:6.2f} {rms / a:9.2e} {a1:14.8g} {abs(a1 - a) / a:10.2e}")
    if out:
        tmp = out + ".tmp"
        with open(tmp, "w") as f:
            f.write("kind,name,absorbed_W\n")
            for n, a in rows:
                f.write(f"group,{n},{a!r}\n")
        os.replace(tmp, out)


if __name__ == "__main__":
    main()
