#!/usr/bin/python3
"""Plots a `cellrad sweep` CSV: error against wall time, log-log, one marker per setting (colour:
patch size, shape: shadows), the Pareto front (the CSV's `pareto` column, worst group power
against wall time) joined by a line.

    plot_sweep.py out/cornell_box_sweep.csv docs/cornell_box_sweep.png [--error group_power_max_error]

Needs matplotlib (Debian: apt-get install -y python3-matplotlib; run with /usr/bin/python3).
"""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--error", default="group_power_max_error",
                    choices=["group_power_max_error", "face_l1_error", "face_max_error"])
    a = ap.parse_args()
    lines = [line for line in open(a.csv, newline="") if not line.startswith("#")]
    rows = list(csv.DictReader(lines))
    reference = next((line[2:].strip() for line in open(a.csv) if line.startswith("# reference")), "")
    floor = 1e-7  # errors of exactly 0 drawn at this level (log axis)
    fig, ax = plt.subplots(figsize=(8, 5.2))
    sizes = sorted({r["division"] for r in rows}, key=int)
    colours = {d: plt.cm.viridis(i / max(1, len(sizes) - 1)) for i, d in enumerate(sizes)}
    markers = {"ray": "o", "exact": "s"}
    for d in sizes:
        for sh, m in markers.items():
            pts = [r for r in rows if r["division"] == d and r["shadows"] == sh]
            if not pts:
                continue
            label = ("whole faces" if d == "0" else f"diag/{d}") + f", {sh}"
            ax.scatter([float(r["wall_s"]) for r in pts], [max(floor, float(r[a.error])) for r in pts],
                       marker=m, color=colours[d], label=label, s=36, edgecolors="k", linewidths=0.4)
    front = sorted((r for r in rows if r["pareto"] == "true"), key=lambda r: float(r["wall_s"]))
    if a.error == "group_power_max_error" and front:
        ax.plot([float(r["wall_s"]) for r in front], [max(floor, float(r[a.error])) for r in front], "r-", lw=1.2,
                label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time per setting, s (prepare + solve, one process)")
    ax.set_ylabel(a.error.replace("_", " ") + " vs reference")
    ax.set_title(reference, fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
