#!/usr/bin/env python3
"""ctest loadtest.tiny_matrix: bench/loadtest end to end on a matrix small enough for a minute.

Runs loadtest.py (the uneven scene x 2 tile sizes + auto x 1 and 2 workers x 0 and 5 ms) in two
passes (the second resumes the first), runs analyze.py, and checks what a user reads: every run
in runs.csv succeeded, its numbers are consistent with each other, every tile size gave the same
pixels, the plots are PNG images, the report has the tables; and that bad arguments fail with a
message naming the flag. One scene, the uneven one (its glass corner is the costly case): each
farm's start and scene warm-up cost more than its runs, and a second scene doubled the test to
about 50 s alone and 78 s beside CI's container build.
"""

import argparse
import csv
import gzip
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

failures = []


def check(condition, message):
    if not condition:
        failures.append(message)
        print(f"FAIL: {message}", file=sys.stderr)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", required=True)
    parser.add_argument("--source", required=True)
    args = parser.parse_args()
    tool = Path(args.source) / "bench/loadtest"
    python = sys.executable

    # The link emulator's own check: a 10 ms link has a >= 20 ms round trip.
    link = subprocess.run([python, str(tool / "link.py")], capture_output=True, text=True,
                          timeout=60)
    check(link.returncode == 0, f"link.py self-check: {link.stdout} {link.stderr}")

    with tempfile.TemporaryDirectory(prefix="tilecast-loadtest-test-") as tmp:
        out = Path(tmp) / "out"
        def matrix(workers):
            return [python, str(tool / "loadtest.py"), "--build", args.build, "--out",
                    str(out), "--scenes", "uneven", "--tile-sizes", "16,whole", "--auto",
                    "--workers", workers, "--latency-ms", "0,5", "--size", "96x64", "--spp",
                    "1", "--repeats", "1", "--seed", "7", "--budget-s", "120"]

        # Half the matrix first; the whole matrix then runs only the other half.
        first = subprocess.run(matrix("1"), capture_output=True, text=True, timeout=120)
        check(first.returncode == 0, f"first pass failed: {first.stderr[-2000:]}")
        second = subprocess.run(matrix("1,2"), capture_output=True, text=True, timeout=150)
        check(second.returncode == 0, f"resumed pass failed: {second.stderr[-2000:]}")
        check("6 runs now, 6 from before" in second.stderr,
              f"the resumed pass did not skip the first 6 runs: {second.stderr[-300:]}")
        with open(out / "runs.csv") as f:
            runs = list(csv.DictReader(f))
        keys = [r["key"] for r in runs]
        check(len(runs) == 12, f"expected 12 runs (3 tile policies x 2 workers x 2 latencies), got "
              f"{len(runs)}")
        check(len(set(keys)) == len(keys), "a run was repeated after resuming")
        digests = defaultdict(set)
        for r in runs:
            check(r["status"] == "ok", f"{r['key']}: {r['status']}")
            if r["status"] != "ok":
                continue
            digests[r["scene"]].add(r["image_sha1"])
            wall = float(r["wall_s"])
            tiles = int(r["tiles"])
            check(wall > 0, f"{r['key']}: wall_s {wall}")
            # auto (--default-tile auto): the largest multiple of 8 giving >= 8 tiles per
            # thread: 24 px (4 x 3 tiles) on 1 worker, 16 px (6 x 4) on 2. Each farm's warm-up
            # job rendered the scene before, so --tile-costs (on by default) cuts the tiles of
            # the glass corner further: more tiles than auto's grid.
            if r["tile_size"] == "auto":
                grid = 4 * 3 if r["workers"] == "1" else 6 * 4
                check(tiles > grid, f"{r['key']}: {tiles} tiles, expected more than auto's grid "
                      f"of {grid} (--tile-costs)")
            else:
                expected_tiles = {"16": 6 * 4, "whole": 1}[r["tile_size"]]
                check(tiles == expected_tiles, f"{r['key']}: {tiles} tiles, expected "
                      f"{expected_tiles}")
            check(abs(float(r["tiles_per_s"]) - tiles / wall) <= 0.02 * tiles / wall + 0.01,
                  f"{r['key']}: tiles_per_s does not match tiles / wall_s")
            check(abs(float(r["mpix_per_s"]) - 96 * 64 / wall / 1e6) < 1e-3 + 0.01 *
                  96 * 64 / wall / 1e6, f"{r['key']}: mpix_per_s does not match the image")
            check(float(r["tile_latency_p50_ms"]) <= float(r["tile_latency_p95_ms"]) <=
                  float(r["tile_latency_p99_ms"]), f"{r['key']}: percentiles out of order")
            check(0 <= float(r["first_tile_s"]) <= wall + 1e-6, f"{r['key']}: first tile "
                  "after the end")
            check(0 <= float(r["tail_s"]) <= wall + 1e-6, f"{r['key']}: tail longer than the job")
            check(int(r["tiles_dispatched"]) >= tiles, f"{r['key']}: fewer tiles dispatched "
                  "than rendered")
            bytes_per_tile_px = 8  # float16 RGBA
            check(int(r["bytes_to_coordinator"]) >= 96 * 64 * bytes_per_tile_px,
                  f"{r['key']}: fewer result bytes than the image's pixels")
            if r["latency_ms"] == "5":
                check(r["link"] == "emulated", f"{r['key']}: 5 ms without the link emulator")
                # Every tile's assignment and result crossed the 5 ms link.
                check(float(r["tile_latency_p50_ms"]) >= 10.0,
                      f"{r['key']}: median tile latency {r['tile_latency_p50_ms']} ms < the "
                      "10 ms round trip")
                # The image's tile results were assigned and rendered during the run, so they
                # crossed the link within its window; bytes_to_coordinator would not do as the
                # bound: it also counts uploads (which do not cross a worker's link) and a late
                # duplicate result of the previous run, forwarded before this run's window.
                check(int(r["bytes_on_wire"]) >= 96 * 64 * bytes_per_tile_px,
                      f"{r['key']}: fewer bytes through the link than the image's tile pixels")
        for scene, d in digests.items():
            check(len(d) == 1, f"{scene}: {len(d)} different images across tile sizes, workers "
                  f"and latencies: {d}")
        with gzip.open(out / "tiles.csv.gz", "rt") as f:
            tile_rows = list(csv.DictReader(f))
        check(sum(1 for t in tile_rows if t["key"].startswith("uneven|16|w1|j1|l0")) == 24,
              "tiles.csv.gz does not hold the 24 tiles of uneven|16|w1|l0")
        # auto's tiles of several sizes still cover the image once.
        auto_pixels = sum((int(t["x1"]) - int(t["x0"])) * (int(t["y1"]) - int(t["y0"]))
                          for t in tile_rows if t["key"].startswith("uneven|auto|w2|j1|l0"))
        check(auto_pixels == 96 * 64, f"the tiles of uneven|auto|w2|l0 cover {auto_pixels} "
              f"pixels, not 96 x 64")

        plots = Path(tmp) / "plots"
        report = plots / "loadtest.md"
        analyze = subprocess.run([python, str(tool / "analyze.py"), "--runs", str(out),
                                  "--plots", str(plots), "--report", str(report)],
                                 capture_output=True, text=True, timeout=120)
        check(analyze.returncode == 0, f"analyze.py failed: {analyze.stderr[-2000:]}")
        check("deterministic=True" in analyze.stdout, f"analyze: {analyze.stdout}")
        for name in ("loadtest_time.png", "loadtest_tail.png", "loadtest_busy.png",
                     "loadtest_model.png"):
            path = plots / name
            data = path.read_bytes() if path.exists() else b""
            check(data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000,
                  f"{name}: not a PNG plot ({len(data)} bytes)")
        text = report.read_text() if report.exists() else ""
        for heading in ("## Same image for every tile size", "## Measured: job time",
                        "## Cost model", "## Simulation checked against the runs"):
            check(heading in text, f"report lacks '{heading}'")
        check("MORE THAN ONE" not in text, "report shows a determinism failure")

        # Bad input: a clear message naming the flag, exit 2, nothing run.
        for flags, needle in ((["--tile-sizes", "16,abc"], "--tile-sizes"),
                              (["--tile-sizes", "600"], "--tile-sizes"),
                              (["--size", "0x10"], "--size"),
                              (["--precision", "float8"], "--precision"),
                              (["--scenes", "no-such-scene"], "--scenes")):
            bad = subprocess.run([python, str(tool / "loadtest.py"), "--build", args.build,
                                  "--out", str(Path(tmp) / "bad")] + flags,
                                 capture_output=True, text=True, timeout=30)
            check(bad.returncode == 2 and needle in bad.stderr,
                  f"{flags}: exit {bad.returncode}, stderr {bad.stderr.strip()}")
        check(not (Path(tmp) / "bad" / "runs.csv").exists(), "a refused matrix wrote runs.csv")

    if failures:
        print(f"{len(failures)} checks failed", file=sys.stderr)
        return 1
    print("loadtest tiny matrix: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
