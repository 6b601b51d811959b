#!/usr/bin/env python3
"""Worst relative group absorbed-power error of a solve's --faces-output CSV against a reference's.

usage: group_error.py SOLVE.csv REFERENCE.csv   (prints the error and the group it is in)

The sweep's headline metric (app/sweep_command.cpp, group_power_max_error): per group the band
mean absorbed power (the CSV's absorbed_W column), |P - P_ref| / P_ref, the largest over the
reference's groups with P_ref > 0; a group missing from SOLVE counts as P = 0.
"""
import csv
import sys


def groups(path):
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["kind"] == "group":
                out[row["name"]] = float(row["absorbed_W"])
    if not out:
        sys.exit(f"group_error.py: {path}: no group rows (is it a --faces-output CSV?)")
    return out


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__.strip().splitlines()[2])
    got, ref = groups(sys.argv[1]), groups(sys.argv[2])
    worst, where = 0.0, ""
    for name, p in ref.items():
        if p > 0:
            e = abs(got.get(name, 0.0) - p) / p
            if e >= worst:
                worst, where = e, name
    print(f"{worst:.6g} {where}")


if __name__ == "__main__":
    main()
