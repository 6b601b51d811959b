#!/usr/bin/env python3
# Compares two `cellrad viewfactors --pair-report` CSVs entry by entry: the test run (first) against a
# reference (second, e.g. --ff-tol 1e-10): largest true error and estimate, entries whose error
# exceeds the test estimate plus the reference's, and estimate / error (min, median, max).
# Usage: compare_pair_reports.py test.csv ref.csv
import csv, sys, statistics
def load(p):
    d = {}
    for r in csv.DictReader(open(p)):
        d[(int(r['i']), int(r['j']))] = (float(r['F_ij']), float(r['error_estimate']))
    return d
test, ref = load(sys.argv[1]), load(sys.argv[2])
keys = set(test) | set(ref)
viol, ratios, maxerr, maxest, n = [], [], 0.0, 0.0, 0
for k in keys:
    F, e = test.get(k, (0.0, 0.0)); G, eg = ref.get(k, (0.0, 0.0))
    err = abs(F - G); n += 1
    maxerr = max(maxerr, err); maxest = max(maxest, e)
    if err > e + eg: viol.append((k, F, G, err, e, eg))
    if err > 0 and e > 0: ratios.append(e / err)
print(f"entries {n}, max true error {maxerr:.3e}, max estimate {maxest:.3e}, violations (err > est + ref est) {len(viol)}")
if ratios: print(f"estimate/error: min {min(ratios):.3g}, median {statistics.median(ratios):.3g}, max {max(ratios):.3g} over {len(ratios)} entries with error > 0")
for v in sorted(viol, key=lambda v: -v[3]/max(v[4],1e-300))[:8]: print("  ", v)
