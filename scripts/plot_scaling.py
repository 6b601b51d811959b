#!/usr/bin/python3
"""Plots bench/results/scaling.csv (bench/run_scaling.sh): log-log, against patch count,
left the solve wall time (converged runs: median, 1 and 2 threads; capped runs: 2 threads, to the
shot cap), right the per-pair cost: ns per candidate pair of the row builds (capped runs, every
size) and ns per receiver update (converged runs, up to 10^4 patches).

    plot_scaling.py bench/results/scaling.csv --out docs/scaling.png

Needs matplotlib (Debian: apt-get install -y python3-matplotlib; run with /usr/bin/python3).
"""
import argparse
import csv
import statistics

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("csv")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    rows = list(csv.DictReader(open(a.csv, newline="")))

    def series(mode, threads, key):
        pts = {}
        for r in rows:
            if r["mode"] == mode and r["threads"] == str(threads):
                pts.setdefault(int(r["patches"]), []).append(float(r[key]))
        xs = sorted(pts)
        return xs, [statistics.median(pts[x]) for x in xs]

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.4))
    for threads, style in ((1, "o--"), (2, "o-")):
        x, y = series("converged", threads, "solve_s")
        left.plot(x, y, style, label=f"converged, {threads} thread{'s' if threads > 1 else ''}")
    cap = next((r["shots"] for r in rows if r["mode"] == "capped"), "?")
    x, y = series("capped", 2, "solve_s")
    left.plot(x, y, "s-", label=f"capped at {cap} shots, 2 threads")
    left.set(xscale="log", yscale="log", xlabel="patches", ylabel="solve wall time (s)",
             title="Whole solve (standard solver)")
    left.grid(True, which="both", alpha=0.3)
    left.legend(fontsize=8)

    x, y = series("capped", 2, "ns_per_candidate")
    right.plot(x, y, "s-", label=f"ns per candidate pair, capped at {cap} shots (build time / rows x patches)")
    x, y = series("converged", 2, "ns_per_update")
    right.plot(x, y, "o-", label="ns per receiver update, converged (solve time / updates)")
    right.set(xscale="log", yscale="log", xlabel="patches", ylabel="ns (wall, 2 threads)",
              title="Per-pair cost")
    right.set_ylim(5, 200)
    right.grid(True, which="both", alpha=0.3)
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
