#!/usr/bin/env python3
"""P* of a ladder under several error models, relative to a reference (issue 14, round 5).

usage: ladder_models.py REFERENCE.csv K1:FILE1.csv K2:FILE2.csv ...

Per group, least squares of P(h) = P* + c h (+ d h^2 | d h log h | d h^1.5) over the ladder
(h = 1/K, FILE group CSVs as bench/fit_reference.py reads); prints each model's
(P* - P_ref) / P_ref and their spread (max - min): how much the extrapolation hangs on the model.
"""
import math
import sys

from group_error import groups as g  # beside this script

def solve(A, b):
    n = len(b); M = [row[:] + [b[i]] for i, row in enumerate(A)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(M[r][c])); M[c], M[p] = M[p], M[c]
        for r in range(n):
            if r != c:
                f = M[r][c] / M[c][c]
                M[r] = [x - f * y for x, y in zip(M[r], M[c])]
    return [M[i][n] / M[i][i] for i in range(n)]
def lsq(cols, y):
    k = len(cols)
    A = [[sum(a * b for a, b in zip(cols[i], cols[j])) for j in range(k)] for i in range(k)]
    b = [sum(a * v for a, v in zip(cols[i], y)) for i in range(k)]
    return solve(A, b)
if len(sys.argv) < 5:
    sys.exit(__doc__.strip().splitlines()[2])
ref = g(sys.argv[1])
ladder = [(float(a.split(":", 1)[0]), g(a.split(":", 1)[1])) for a in sys.argv[2:]]
hs = [1.0 / k for k, _ in ladder]
models = {
 "h": lambda h: [1, h],
 "h,h2": lambda h: [1, h, h * h],
 "h,hlogh": lambda h: [1, h, h * math.log(h)],
 "h,h1.5": lambda h: [1, h, h ** 1.5],
}
print("group       " + "".join("%12s" % m for m in models) + "   spread")
for n in ref:
    y = [d[n] for _, d in ladder]
    out = []
    for m, f in models.items():
        cols = list(zip(*[f(h) for h in hs]))
        out.append(lsq([list(c) for c in cols], y)[0])
    print("%-12s" % n + "".join("%12.3e" % ((v - ref[n]) / ref[n]) for v in out) + "   %.2e" % ((max(out) - min(out)) / ref[n]))
