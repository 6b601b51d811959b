#!/usr/bin/env python3
"""Per-group relative error table: group_table.py REFERENCE.csv FILE.csv ... (one row per FILE: (P - P_ref) / P_ref per group, and the worst)."""
import sys

from group_error import groups as g  # beside this script

ref = g(sys.argv[1])
names = list(ref)
print("%-22s" % "file" + "".join("%12s" % n[:11] for n in names) + "   worst")
for p in sys.argv[2:]:
    x = g(p)
    e = [(x[n] - ref[n]) / ref[n] for n in names]
    print("%-22s" % p.split("/")[-1][:22] + "".join("%12.2e" % v for v in e) + "   %.2e" % max(map(abs, e)))
