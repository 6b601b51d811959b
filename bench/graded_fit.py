#!/usr/bin/env python3
"""Fit of graded ladders, base h and level L (issue 14, round 5).

usage: graded_fit.py REFERENCE.csv K:L:FILE.csv ...

Per group, least squares of P = P* + a h^2 + b (h 2^-L)^p over meshes from diagonal / K with L
levels of shadow-boundary refinement (L = 0: the uniform mesh), p on a grid over [0.5, 2]: the
base mesh's unrefined part (h^2) and the refined boundary part. Prints P*, its difference from
REFERENCE, p and the fit's rms residual relative to P*.
"""
import math
import sys

from group_error import groups  # beside this script


def lsq(cols, y):
    k = len(cols)
    m = [[sum(a * b for a, b in zip(cols[i], cols[j])) for j in range(k)] + [sum(a * v for a, v in zip(cols[i], y))]
         for i in range(k)]
    for c in range(k):
        p = max(range(c, k), key=lambda r: abs(m[r][c]))
        m[c], m[p] = m[p], m[c]
        for r in range(k):
            if r != c:
                f = m[r][c] / m[c][c]
                m[r] = [x - f * z for x, z in zip(m[r], m[c])]
    coef = [m[i][k] / m[i][i] for i in range(k)]
    rms = math.sqrt(sum((sum(coef[i] * cols[i][n] for i in range(k)) - y[n]) ** 2 for n in range(len(y))) / len(y))
    return coef, rms


def main():
    if len(sys.argv) < 6:
        sys.exit(__doc__.strip().splitlines()[2])
    ref = groups(sys.argv[1])
    data = []
    for a in sys.argv[2:]:
        k, lvl, path = a.split(":", 2)
        data.append((1.0 / float(k), int(lvl), groups(path)))
    for n in ref:
        y = [d[n] for _, _, d in data]
        best = None
        for i in range(151):
            p = 0.5 + 0.01 * i
            cols = [[1.0] * len(data), [h * h for h, _, _ in data], [(h * 2.0 ** -l) ** p for h, l, _ in data]]
            coef, rms = lsq(cols, y)
            if best is None or rms < best[1]:
                best = (coef, rms, p)
        coef, rms, p = best
        print(f"{n:<12} P* {coef[0]:.8g}  vs reference {(coef[0] - ref[n]) / ref[n]:+.2e}  p {p:.2f}  rms/P* {rms / coef[0]:.1e}")


if __name__ == "__main__":
    main()
