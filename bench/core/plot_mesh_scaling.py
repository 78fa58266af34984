#!/usr/bin/env python3
"""Plots tilecast_bench_mesh_import --summary CSV: primary-ray time, BVH build time and BVH
memory against triangle count (bench/results/mesh_scaling.png)."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(summary: str, out: str) -> None:
    rows = list(csv.DictReader(open(summary)))
    tris = [int(r["triangles"]) for r in rows]
    ray_ns = [float(r["primary_ns_per_ray"]) for r in rows]
    build_ns = [float(r["bvh_build_s"]) / t * 1e9 for r, t in zip(rows, tris)]
    bvh_b = [int(r["bvh_bytes"]) / t for r, t in zip(rows, tris)]
    mesh_b = [int(r["mesh_bytes"]) / t for r, t in zip(rows, tris)]
    threads, size = rows[0]["threads"], rows[0]["size"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    ax = axes[0]
    ax.plot(tris, ray_ns, "o-", label="measured")
    # What linear growth from the smallest mesh would give, for comparison.
    ax.plot(tris, [ray_ns[0] * t / tris[0] for t in tris], ":", color="grey", label="linear in triangles")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylim(ray_ns[0] / 2, max(ray_ns) * 20)
    ax.set_xlabel("triangles")
    ax.set_ylabel(f"ns per primary ray ({threads} threads, {size}x{size})")
    ax.set_title("Primary-ray time")
    ax.legend()
    ax = axes[1]
    ax.plot(tris, build_ns, "o-")
    ax.set_xscale("log")
    ax.set_xlabel("triangles")
    ax.set_ylabel("BVH build, ns per triangle")
    ax.set_ylim(0, max(build_ns) * 1.1)
    ax.set_title("Embree BVH build")
    ax = axes[2]
    ax.plot(tris, bvh_b, "o-", label="BVH")
    ax.plot(tris, mesh_b, "s-", label="mesh (positions + indices)")
    ax.set_xscale("log")
    ax.set_ylim(0, max(bvh_b) * 1.2)
    ax.set_xlabel("triangles")
    ax.set_ylabel("bytes per triangle")
    ax.set_title("Memory")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
