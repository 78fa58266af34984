#!/usr/bin/env python3
"""Plots accuracy_sweep CSVs: relMSE against median render time, log-log, Pareto front marked.

Usage: plot_accuracy.py bench/results/accuracy_<scene>.csv ... --out-dir bench/results
Writes accuracy_<scene>.png per CSV and prints the Pareto front of each as a markdown table.
"""
import argparse
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(path) as f:
        header = f.readline().strip()
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("render_s", "total_s", "rmse", "relmse", "psnr_db"):
            r[k] = float(r[k])
    return header, rows


def pareto(rows):
    """Settings no other setting beats on both time and relMSE (render knobs only).

    Filter rows are left out: each is measured against a reference with its own filter, so its
    error is not comparable with the others'."""
    front, best = [], float("inf")
    rows = [r for r in rows if r["knob"] != "filter"]
    for r in sorted(rows, key=lambda r: (r["total_s"], r["relmse"])):
        if r["relmse"] < best:
            front.append(r)
            best = r["relmse"]
    return front


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("csvs", nargs="+")
    parser.add_argument("--out-dir", default="bench/results")
    args = parser.parse_args()
    colours = {"spp": "C0", "max_depth": "C1", "light_samples": "C2", "grid": "0.7",
               "build_quality": "C4", "robust": "C5", "compact": "C6", "tile_precision": "C8",
               "preset": "C3", "filter": "C9", "min_ray_weight": "C7", "preset_weight": "0.45"}
    for path in args.csvs:
        header, rows = read(path)
        scene = rows[0]["scene"]
        fig, ax = plt.subplots(figsize=(7, 5))
        # Texture LOD rows: one line per lookup mode, so cones and point sampling read as two
        # curves over spp.
        for mode, colour in (("cone", "C0"), ("point", "C3")):
            pts = sorted((r for r in rows if r["knob"] == "texture_filtering"
                          and r["value"].startswith(mode + "/")), key=lambda r: r["total_s"])
            if pts:
                ax.plot([r["total_s"] for r in pts], [r["relmse"] for r in pts], "o-", color=colour,
                        ms=4, label=f"texture_filtering={mode}", zorder=3)
                for r in pts:
                    ax.annotate(r["value"].split("/")[1] + " spp", (r["total_s"], r["relmse"]),
                                textcoords="offset points", xytext=(5, 5 if mode == "cone" else -12),
                                fontsize=8, color=colour)
        for knob, colour in colours.items():
            pts = [r for r in rows if r["knob"] == knob]
            if not pts:
                continue
            ax.scatter([r["total_s"] for r in pts], [r["relmse"] for r in pts], s=60 if knob == "preset" else 18,
                       color=colour, label=knob, marker="*" if knob == "preset" else "o", zorder=3)
            if knob in ("preset", "filter", "preset_weight", "min_ray_weight"):
                for r in pts:
                    ax.annotate(r["value"], (r["total_s"], r["relmse"]), textcoords="offset points",
                                xytext=(5, 5), fontsize=9)
        front = pareto(rows)
        ax.plot([r["total_s"] for r in front], [r["relmse"] for r in front], "k--", lw=1,
                label="Pareto front", zorder=2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median wall time per frame, build + render [s]")
        ax.set_ylabel("relMSE vs converged reference (eps 0.01)")
        ax.set_title(f"{scene}: error against time")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        # A filter-only sweep (--only filter) gets its own file next to the full sweep's.
        only_filters = all(r["knob"] == "filter" for r in rows)
        only_lod = all(r["knob"] == "texture_filtering" for r in rows)
        only_adaptive = all(r["knob"] in ("min_ray_weight", "preset", "preset_weight") for r in rows)
        name = (f"accuracy_filters_{scene}.png" if only_filters
                else f"accuracy_texture_lod_{scene}.png" if only_lod
                else f"accuracy_adaptive_depth_{scene}.png" if only_adaptive
                else f"accuracy_{scene}.png")
        out = os.path.join(args.out_dir, name)
        fig.savefig(out, dpi=110)
        print(f"\n### {scene} — Pareto front ({header.lstrip('# ')})\n")
        print("| knob | value | spp | depth | light samples | time [s] | RMSE | PSNR [dB] | relMSE |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in front:
            print(f"| {r['knob']} | {r['value']} | {r['spp']} | {r['max_depth']} | {r['light_samples']} | "
                  f"{r['total_s']:.4f} | {r['rmse']:.4g} | {r['psnr_db']:.2f} | {r['relmse']:.4g} |")
        print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
