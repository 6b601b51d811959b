#!/usr/bin/python3
"""Plots standard vs blocked on the buildings from bench/results/buildings_summary.csv.

    plot_buildings.py --out docs/buildings_standard_vs_blocked.png bench/results/buildings_summary.csv

Left: user CPU seconds of the whole process against the patch count (log-log), one line per
solver; shot-capped rows (converged = false: the 10^6 building's first 3000 shots) drawn hollow.
Middle: the speed-up standard / blocked in user CPU (a range where the blocked run was repeated at
another load). Right: peak resident memory. The CSV's
`source` column says which bench file and command each row comes from. Needs matplotlib
(Debian: apt-get install -y python3-matplotlib; run with /usr/bin/python3).
"""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    with open(a.csv, newline="") as f:
        rows = list(csv.DictReader(f))
    by = {}
    for r in rows:
        by.setdefault(r["solver"], []).append(r)
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    style = {"standard": ("tab:blue", "o"), "blocked": ("tab:red", "s")}
    for solver, rs in by.items():
        rs.sort(key=lambda r: (int(r["patches"]), float(r["user_s"])))
        c, m = style.get(solver, ("k", "^"))
        # Lines join the converged rows only (the fastest run of a size); shot-capped rows stand alone.
        conv = {}
        for r in rs:
            if r["converged"] == "true":
                conv.setdefault(int(r["patches"]), r)
        n = sorted(conv)
        ax[0].plot(n, [float(conv[k]["user_s"]) for k in n], color=c, label=solver + " (converged)")
        ax[2].plot(n, [float(conv[k]["peak_mib"]) for k in n], color=c, label=solver + " (converged)")
        for r in rs:
            face = c if r["converged"] == "true" else "none"
            ax[0].scatter(int(r["patches"]), float(r["user_s"]), marker=m, facecolors=face, edgecolors=c, zorder=3)
            ax[2].scatter(int(r["patches"]), float(r["peak_mib"]), marker=m, facecolors=face, edgecolors=c, zorder=3)
    # Speed-up per size: every blocked run of a size against its standard run (a vertical range
    # where the blocked run was repeated at another load).
    std = {r["size"]: r for r in by.get("standard", [])}
    for size, sr in sorted(std.items(), key=lambda kv: int(kv[1]["patches"])):
        ups = [float(sr["user_s"]) / float(b["user_s"]) for b in by.get("blocked", []) if b["size"] == size]
        if not ups:
            continue
        x = int(sr["patches"])
        face = "k" if sr["converged"] == "true" else "none"
        ax[1].vlines(x, min(ups), max(ups), color="k")
        ax[1].scatter([x] * len(ups), ups, marker="o", facecolors=face, edgecolors="k", zorder=3)
        label = f"{min(ups):.1f}x" if len(ups) == 1 else f"{min(ups):.1f}-{max(ups):.1f}x"
        ax[1].annotate(label, (x, max(ups)), textcoords="offset points", xytext=(5, 2))
    ax[1].axhline(1.0, color="grey", lw=0.8)
    ax[0].set(xscale="log", yscale="log", xlabel="patches", ylabel="user CPU [s]",
              title="time (hollow: first 3000 shots, else converged at 1e-3)")
    ax[1].set(xscale="log", xlabel="patches", ylabel="standard / blocked (user CPU)", title="speed-up of blocking")
    ax[2].set(xscale="log", yscale="log", xlabel="patches", ylabel="peak RSS [MiB]", title="peak memory")
    for x in ax[0], ax[2]:
        x.legend()
    for x in ax:
        x.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
