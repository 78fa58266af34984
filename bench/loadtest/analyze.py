#!/usr/bin/env python3
"""Turns a load test's runs.csv and tiles.csv.gz into medians, a fitted cost model, a
discrete-event simulation checked against the runs and extrapolated past this machine, PNG plots
and a markdown report.

    /usr/bin/python3 bench/loadtest/analyze.py --runs OUT_DIR --plots PLOT_DIR --report FILE.md

The cost model (fitted per network condition over every scene and worker count):

    T(s) = t0 + c_tile n(s) + LS(s)

n(s) tiles of side s; LS(s) the time P = min(workers x threads, cores) render threads take for
the tiles in dispatch order when each tile goes to the thread that is free first (greedy list
scheduling), from the scene's cost map (the tile render times of its smallest-tile run): the
per-pixel work / P and the tail that the last, or costliest, tiles leave; c_tile the fixed cost
of a tile (dispatch, round trip, encode, assembly) and t0 a constant per job (upload, the first
round trip, encoding the image), both from a least-squares fit.

The simulation replays the coordinator's scheduler (tile order centre-out, a window per worker of
threads + rate x 50 ms that starts at 2 x threads, tail-end duplicates on idle workers, first
result wins) over workers whose render threads share `cores` CPUs (processor sharing), with the
measured per-tile overheads, the network delay each way, and the scene's cost map.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import heapq
import json
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from loadtest import Cell  # noqa: E402  (the run keys of runs.csv)


def label_order(label: str) -> int:
    """Sorts tile labels by size: numbers, then whole, then auto."""
    return {"whole": 10 ** 6, "auto": 10 ** 7}.get(label, 0) or int(label)


def tile_value(label: str, width: int, height: int) -> int:
    return max(width, height) if label == "whole" else int(label)


def load_runs(path: Path) -> list[dict]:
    with open(path) as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    for r in rows:
        for k in ("width", "height", "spp", "workers", "threads_per_worker", "jobs", "latency_ms",
                  "bandwidth_mbit", "tiles", "repeat", "tiles_dispatched", "tiles_duplicated",
                  "tiles_reissued", "duplicate_results", "bytes_to_coordinator"):
            r[k] = int(r[k])
        for k in ("wall_s", "mpix_per_s", "tiles_per_s", "tile_latency_p50_ms",
                  "tile_latency_p95_ms", "tile_latency_p99_ms", "first_tile_s", "tail_s",
                  "last_vs_median", "worker_busy_fraction", "render_s", "coordinator_cpu_s",
                  "worker_cpu_s"):
            r[k] = float(r[k])
    return rows


def cell_key(r: dict) -> tuple:
    return (r["scene"], r["workers"], r["jobs"], r["latency_ms"], r["bandwidth_mbit"],
            r["precision"])


def medians(rows: list[dict]) -> dict:
    """(cell, tile label) -> median of every numeric column, plus the run count."""
    groups = defaultdict(list)
    for r in rows:
        groups[(cell_key(r), r["tile_size"])].append(r)
    out = {}
    for key, runs in groups.items():
        m = {"runs": len(runs), "tiles": runs[0]["tiles"],
             "image_sha1": {r["image_sha1"] for r in runs}}
        for k in ("wall_s", "tail_s", "first_tile_s", "worker_busy_fraction", "tiles_per_s",
                  "tile_latency_p50_ms", "tile_latency_p95_ms", "tile_latency_p99_ms",
                  "last_vs_median", "coordinator_cpu_s", "render_s", "tiles_duplicated",
                  "tiles_reissued", "bytes_to_coordinator", "mpix_per_s"):
            m[k] = statistics.median(r[k] for r in runs)
        m["tiles_auto"] = statistics.median(r["tiles"] for r in runs)
        walls = sorted(r["wall_s"] for r in runs)
        # Run-to-run spread: interquartile range over the median.
        m["spread"] = ((walls[(3 * len(walls)) // 4] - walls[len(walls) // 4]) / m["wall_s"]
                       if len(walls) >= 4 else float("nan"))
        out[key] = m
    return out


def held_out_ratio(rows: list[dict], cell: tuple, candidate: str) -> float:
    """`candidate`'s time over the best fixed size's, with the best chosen on half the repeats
    and both timed on the other half (then the halves swapped, and the two ratios' geometric
    mean): the best of several noisy medians is biased low (the winner's curse), a held-out
    comparison is not. NaN with fewer than 2 repeats."""
    runs = defaultdict(lambda: ([], []))
    for r in rows:
        if cell_key(r) == cell:
            runs[r["tile_size"]][r["repeat"] % 2].append(r["wall_s"])
    if candidate not in runs:
        return float("nan")
    ratios = []
    for pick, judge in ((0, 1), (1, 0)):
        fixed = {k: v for k, v in runs.items() if k != "auto" and v[pick] and v[judge]}
        if not fixed or not runs[candidate][judge]:
            return float("nan")
        best = min(fixed, key=lambda k: statistics.median(fixed[k][pick]))
        ratios.append(statistics.median(runs[candidate][judge]) /
                      statistics.median(fixed[best][judge]))
    return math.sqrt(ratios[0] * ratios[1])


class CostMap:
    """Render microseconds per block of `block` pixels, from one run's tiles."""

    def __init__(self, width: int, height: int, block: int, tiles: list[dict]):
        self.width, self.height, self.block = width, height, block
        self.grid = np.zeros(((height + block - 1) // block, (width + block - 1) // block))
        for t in tiles:
            self.grid[t["y0"] // block, t["x0"] // block] += t["render_us"]
        self.total_us = float(self.grid.sum())
        self.pixels = width * height
        self.per_tile_s = 0.0  # Render time of a tile beyond its pixels' (see model_terms).
        self.set_grid(self.grid)

    def set_grid(self, grid: np.ndarray) -> None:
        """Each block's cost spread evenly over its pixels, summed into an integral image, so
        that any rectangle's cost is four lookups."""
        b = self.block
        areas = np.zeros_like(grid)
        for y in range(grid.shape[0]):
            for x in range(grid.shape[1]):
                areas[y, x] = ((min((y + 1) * b, self.height) - y * b) *
                               (min((x + 1) * b, self.width) - x * b))
        density = np.repeat(np.repeat(grid / np.maximum(areas, 1), b, 0), b, 1)
        density = density[:self.height, :self.width]
        self.integral = np.zeros((self.height + 1, self.width + 1))
        self.integral[1:, 1:] = density.cumsum(0).cumsum(1)

    def rect_cost(self, x0: int, y0: int, x1: int, y1: int) -> float:
        i = self.integral
        return float(i[y1, x1] - i[y0, x1] - i[y1, x0] + i[y0, x0])

    def tile_costs(self, size: int) -> np.ndarray:
        """Render microseconds of each tile of side `size`, edge tiles clipped."""
        return np.array([self.rect_cost(x, y, min(x + size, self.width),
                                        min(y + size, self.height))
                         for y in range(0, self.height, size)
                         for x in range(0, self.width, size)])


def load_cost_maps(tiles_path: Path, rows: list[dict]) -> dict:
    """Per scene: the cost map of its smallest-tile run on the fewest workers, no latency."""
    by_key = {r["key"]: r for r in rows}
    candidates = {}
    for r in rows:
        if r["policy"] != "fixed" or r["tile_size"] == "whole" or r["repeat"] != 0:
            continue
        rank = (r["workers"] * r["threads_per_worker"], r["latency_ms"], int(r["tile_size"]),
                r["jobs"])
        if r["scene"] not in candidates or rank < candidates[r["scene"]][0]:
            candidates[r["scene"]] = (rank, r["key"])
    wanted = {key: scene for scene, (_, key) in candidates.items()}
    tiles = defaultdict(list)
    first_job = {}
    with gzip.open(tiles_path, "rt") as f:
        for t in csv.DictReader(f):
            if t["key"] not in wanted:
                continue
            # One job's tiles only (a run with several jobs renders the same image each time).
            first_job.setdefault(t["key"], t["job"])
            if t["job"] != first_job[t["key"]]:
                continue
            tiles[t["key"]].append({k: int(float(t[k])) for k in ("x0", "y0", "x1", "y1",
                                                                   "render_us")})
    maps = {}
    for key, scene in wanted.items():
        r = by_key[key]
        if tiles[key]:
            maps[scene] = CostMap(r["width"], r["height"], int(r["tile_size"]), tiles[key])
    return maps


def load_edges(tiles_path: Path, rows: list[dict]) -> dict:
    """Per run key (first repeats): seconds from submit to the first assignment, and from the
    last accepted tile to the job's end (the image written)."""
    wall = {r["key"]: r["wall_s"] for r in rows}
    first_assigned, last_accepted = {}, {}
    with gzip.open(tiles_path, "rt") as f:
        for t in csv.DictReader(f):
            key = t["key"]
            a, b = float(t["assigned_ms"]), float(t["accepted_ms"])
            first_assigned[key] = min(first_assigned.get(key, a), a)
            last_accepted[key] = max(last_accepted.get(key, b), b)
    return {k: (first_assigned[k] / 1e3, max(0.0, wall[k] - last_accepted[k] / 1e3))
            for k in first_assigned if k in wall}


def cell_key_r0(cell: tuple, label: str) -> str:
    """The runs.csv key of the cell's first repeat, whose tiles went to tiles.csv.gz."""
    scene, workers, jobs, latency, bandwidth, precision = cell
    return Cell(scene, "auto" if label == "auto" else "fixed", label, workers, jobs, latency,
                bandwidth, precision).key(0)


def worker_overhead_per_tile(rows: list[dict], scene: str) -> float:
    """Render seconds a tile costs beyond its pixels (set-up, film, encode), from the runs of one
    worker: the slope of their render time against their tile count."""
    pts = [(r["tiles"], r["render_s"]) for r in rows if r["scene"] == scene and
           r["workers"] * r["threads_per_worker"] == 1 and r["jobs"] == 1]
    if len(pts) < 2 or len({p[0] for p in pts}) < 2:
        return 0.0
    a = np.array([[1.0, p[0]] for p in pts])
    return float(least_squares_nonnegative(a, np.array([p[1] for p in pts]))[1])


def list_schedule(costs: np.ndarray, p: int) -> float:
    """Makespan of tiles in dispatch order on p render threads, each tile to the thread free
    first (greedy list scheduling): the work / p and the tail of the last tiles, no network."""
    free = [0.0] * p
    for c in costs:
        heapq.heappush(free, heapq.heappop(free) + c)
    return max(free)


def model_terms(cmap: CostMap, size: int, workers: int, jobs: int, threads: int,
                cores: int) -> tuple[float, int, int]:
    """(list-schedule time, tiles, P) of the cost model for one cell and tile size."""
    costs, _ = tile_costs_in_order(cmap, size)
    costs = [c + cmap.per_tile_s for c in costs]
    p = min(workers * threads, cores)
    return list_schedule(np.array(costs * jobs), p), len(costs) * jobs, p


def least_squares_nonnegative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares with every coefficient >= 0 (active set: drop a negative one and refit);
    small enough problems that this is exact."""
    active = list(range(a.shape[1]))
    while True:
        sol = np.zeros(a.shape[1])
        if active:
            sol[active] = np.linalg.lstsq(a[:, active], b, rcond=None)[0]
        negative = [k for k in active if sol[k] < 0]
        if not negative:
            return sol
        active.remove(min(negative, key=lambda k: sol[k]))


def fit_model(cells: dict, maps: dict, cores: int) -> dict:
    """t0 and c_tile per network condition: T = t0 + c_tile n + LS(s), least squares."""
    by_condition = defaultdict(list)
    for (cell, label), m in cells.items():
        scene, workers, jobs, latency, bandwidth, precision = cell
        if label == "auto" or scene not in maps:
            continue
        by_condition[(latency, bandwidth)].append((cell, label, m))
    params = {}
    for cond, items in by_condition.items():
        a_rows, b = [], []
        for cell, label, m in items:
            scene, workers, jobs, *_ = cell
            cmap = maps[scene]
            schedule, n, p = model_terms(cmap, tile_value(label, cmap.width, cmap.height),
                                         workers, jobs, THREADS[0], cores)
            a_rows.append([1.0, n])
            b.append(m["wall_s"] - schedule)
        if len(b) < 3:
            continue
        a, bv = np.array(a_rows), np.array(b)
        sol = least_squares_nonnegative(a, bv)
        residual = bv - a @ sol
        params[cond] = {"t0_s": float(sol[0]), "c_tile_s": float(sol[1]), "cells": len(b),
                        "rms_residual_s": float(np.sqrt(np.mean(residual ** 2)))}
    return params


def predict(cmap: CostMap, size: int, workers: int, jobs: int, threads: int, cores: int,
            prm: dict) -> float:
    schedule, n, _ = model_terms(cmap, size, workers, jobs, threads, cores)
    return prm["t0_s"] + prm["c_tile_s"] * n + schedule


def candidate_sizes(cmap: CostMap) -> list[int]:
    whole = max(cmap.width, cmap.height)
    sizes = list(range(cmap.block, min(512, whole) + 1, cmap.block))
    return sorted(set(sizes + [whole]))


# ---- Discrete-event simulation --------------------------------------------------------------

THREADS = [1]


class Simulation:
    """One job (or several at once) through the coordinator's scheduler; returns the job time.

    Workers pull through their windows; a tile's life: assignment leaves the coordinator, arrives
    after `delay_s`, waits for a free render thread, renders (its cost map time plus
    `worker_overhead_s`, slowed when more render threads are busy than `cores`), its result
    travels `delay_s` (+ bytes / bandwidth) back and queues for the coordinator, which spends
    `coordinator_s` (+ bytes / `coordinator_bytes_per_s`, its network interface) per result
    (accept, store, paste) on one thread, then refills the window. The window follows the
    coordinator's rule (server/tile_scheduler.cpp, UpdateWindow): threads + ceil(threads / render
    time x (round trip + window target)), smoothed over results, from 2 x threads at the start.
    """

    def __init__(self, tile_costs_s: list[float], tile_bytes: list[int], workers: int,
                 threads: int, cores: int, delay_s: float, bytes_per_s: float,
                 coordinator_s: float, worker_overhead_s: float, window_target_s: float = 0.05,
                 duplicates: bool = True, coordinator_bytes_per_s: float = 0.0):
        self.costs = tile_costs_s
        self.bytes = tile_bytes
        self.W, self.T, self.cores = workers, threads, cores
        self.delay, self.bw = delay_s, bytes_per_s
        self.c_coord, self.c_worker = coordinator_s, worker_overhead_s
        self.window_target = window_target_s
        self.duplicates = duplicates
        self.coord_bw = coordinator_bytes_per_s

    def run(self) -> dict:
        n = len(self.costs)
        pending = list(range(n))  # Front: next to dispatch (already centre-out).
        pending.reverse()
        done = [False] * n
        holders = defaultdict(set)
        events = []  # (time, seq, kind, data)
        seq = 0

        def push(t, kind, data):
            nonlocal seq
            seq += 1
            heapq.heappush(events, (t, seq, kind, data))

        window = [min(2 * self.T, 512)] * self.W
        inflight = [0] * self.W
        render_ewma = [0.0] * self.W
        trip_ewma = [0.0] * self.W
        assigned_at = {}  # (worker, tile) -> time
        held = {}  # (worker, tile) -> time the worker held it (arrival to render end)
        arrived_at = {}
        queue = [[] for _ in range(self.W)]  # Tiles arrived, waiting for a thread.
        running = {}  # (worker, tile) -> remaining work in seconds at full speed.
        busy_threads = [0] * self.W
        coord_free = 0.0
        last_t = 0.0
        done_count = 0
        dispatched = 0
        dup_count = 0

        def speed():
            active = len(running)
            return 1.0 if active <= self.cores else self.cores / active

        def assign(w, now):
            nonlocal dispatched
            while inflight[w] < window[w]:
                tile = None
                while pending:
                    cand = pending.pop()
                    if not done[cand]:
                        tile = cand
                        break
                if tile is None:
                    return
                holders[tile].add(w)
                inflight[w] += 1
                dispatched += 1
                assigned_at[(w, tile)] = now
                push(now + self.delay, "arrive", (w, tile))

        def start_renders(w, now):
            while queue[w] and busy_threads[w] < self.T:
                tile = queue[w].pop(0)
                busy_threads[w] += 1
                if shared:
                    running[(w, tile)] = self.costs[tile] + self.c_worker
                else:  # A core per render thread: the render ends when its cost says.
                    push(now + self.costs[tile] + self.c_worker, "finish", (w, tile))
            if shared:
                reschedule(now)

        version = [0]
        # Processor sharing only when render threads outnumber the cores.
        shared = self.W * self.T > self.cores

        def reschedule(now):
            # One live check at a time: an older one (the set of renders changed since) is
            # ignored when it comes up.
            version[0] += 1
            if running:
                key = min(running, key=running.get)
                push(now + running[key] / speed(), "check", version[0])

        def advance(now):
            nonlocal last_t
            dt = now - last_t
            if dt > 0 and running:
                s = speed()
                for k in running:
                    running[k] -= dt * s
            last_t = now

        for w in range(self.W):
            assign(w, 0.0)
        end_time = None
        first_result = None
        while events:
            now, _, kind, data = heapq.heappop(events)
            advance(now)
            if kind == "arrive":
                w, tile = data
                if done[tile]:
                    inflight[w] -= 1
                    holders[tile].discard(w)
                    assigned_at.pop((w, tile), None)
                    continue
                queue[w].append(tile)
                arrived_at[(w, tile)] = now
                start_renders(w, now)
            elif kind in ("check", "finish"):
                if kind == "check" and data != version[0]:
                    continue
                if kind == "finish":
                    finished = [data]
                else:
                    finished = [k for k, rem in running.items() if rem <= 1e-9]
                    for k in finished:
                        del running[k]
                for k in finished:
                    w, tile = k
                    busy_threads[w] -= 1
                    held[k] = now - arrived_at.pop(k)
                    back = self.delay + (self.bytes[tile] / self.bw if self.bw else 0.0)
                    push(now + back, "result", (w, tile))
                    start_renders(w, now)
                if not finished and shared:
                    reschedule(now)
            elif kind == "result":
                w, tile = data
                start = max(now, coord_free)
                coord_free = start + self.c_coord + (self.bytes[tile] / self.coord_bw
                                                     if self.coord_bw else 0.0)
                push(coord_free, "accepted", (w, tile))
            elif kind == "accepted":
                w, tile = data
                inflight[w] -= 1
                holders[tile].discard(w)
                key = (w, tile)
                render = self.costs[tile] + self.c_worker
                trip = max(0.0, now - assigned_at.pop(key) - held.pop(key))
                first = render_ewma[w] == 0.0
                render_ewma[w] = render if first else 0.8 * render_ewma[w] + 0.2 * render
                trip_ewma[w] = trip if first else 0.8 * trip_ewma[w] + 0.2 * trip
                rate = self.T / max(render_ewma[w], 1e-6)
                window[w] = min(512, max(self.T + 1, self.T + math.ceil(
                    rate * (trip_ewma[w] + self.window_target))))
                if not done[tile]:
                    done[tile] = True
                    done_count += 1
                    if not holders[tile]:
                        del holders[tile]
                    first_result = first_result if first_result is not None else now
                    if done_count == n:
                        end_time = now
                        break
                assign(w, now)
                # With the queue empty, each idle worker gets a copy of a tile still out with one
                # holder, the most recently dispatched first (the scheduler's PickDuplicate).
                if not pending and self.duplicates:
                    idle = [o for o in range(self.W) if inflight[o] == 0]
                    if idle:
                        single = sorted((t for t, h in holders.items()
                                         if not done[t] and len(h) == 1), reverse=True)
                        for other, tile in zip(idle, single):
                            holders[tile].add(other)
                            inflight[other] += 1
                            dispatched += 1
                            dup_count += 1
                            assigned_at[(other, tile)] = now
                            push(now + self.delay, "arrive", (other, tile))
        return {"wall_s": end_time if end_time is not None else float("nan"),
                "first_tile_s": first_result, "dispatched": dispatched,
                "duplicates": dup_count, "coordinator_busy": n * self.c_coord / end_time
                if end_time else float("nan")}


def centre_out(cmap: CostMap, size: int) -> list[tuple[int, int, int, int]]:
    rects = []
    for y in range(0, cmap.height, size):
        for x in range(0, cmap.width, size):
            rects.append((x, y, min(x + size, cmap.width), min(y + size, cmap.height)))
    cx, cy = cmap.width / 2, cmap.height / 2
    order = sorted(range(len(rects)), key=lambda i: (
        ((rects[i][0] + rects[i][2]) / 2 - cx) ** 2 + ((rects[i][1] + rects[i][3]) / 2 - cy) ** 2,
        i))
    return [rects[i] for i in order]


def tile_costs_in_order(cmap: CostMap, size: int) -> tuple[list, list]:
    """Render seconds of each tile in dispatch order."""
    rects = centre_out(cmap, size)
    return [cmap.rect_cost(*r) / 1e6 for r in rects], rects


def auto_tile_size(width: int, height: int, threads: int) -> int:
    """The coordinator's --default-tile auto (server/tile_scheduler.cpp, AutoTileSize)."""
    largest = math.sqrt(width * height / (8.0 * max(threads, 1)))
    return min(max(int(largest / 8.0) * 8, 16), 64)


def half_point(start: int, length: int, smallest: int) -> int:
    """Where a side is halved: on the 8-px grid from its start, both parts at least `smallest` px
    (server/tile_plan.cpp, HalfPoint); start + length when that cannot be."""
    if length < 2 * smallest:
        return start + length
    half = (length // 2 + 7) // 8 * 8
    if length - half < smallest:
        half = length // 2 // 8 * 8
    return start + half


def cost_aware_tiles(cmap: CostMap, size: int, threads: int, split: bool,
                     smallest: int = 8, share_fraction: float = 0.125) -> tuple[list, list]:
    """The coordinator's --tile-costs (server/tile_plan.cpp, PlanTilesByCost): tiles cut and
    ordered by the costs a previous job of the same scene measured (taken here as exactly this
    cost map, so an upper bound on what it buys).

    With `split`, a tile that would cost more than `share_fraction` of one thread's share of the
    frame is cut into quarters, again and again down to `smallest` px. Then the costliest tile
    goes first (longest processing time first), so no expensive tile starts late. Without it
    (ordering alone, not built), only the order changes."""
    share_us = cmap.total_us / max(threads, 1)
    rects = centre_out(cmap, size)
    if split:
        out = []
        stack = list(reversed(rects))
        while stack:
            x0, y0, x1, y1 = stack.pop()
            w, h = x1 - x0, y1 - y0
            xm = half_point(x0, w, smallest)
            ym = half_point(y0, h, smallest)
            if cmap.rect_cost(x0, y0, x1, y1) <= share_fraction * share_us or \
                    (xm == x1 and ym == y1):
                out.append((x0, y0, x1, y1))
                continue
            # xm and ym never pass x1 and y1; a side that is not halved leaves empty parts.
            for part in ((x0, y0, xm, ym), (xm, y0, x1, ym), (x0, ym, xm, y1), (xm, ym, x1, y1)):
                if part[0] < part[2] and part[1] < part[3]:
                    stack.append(part)
        rects = out
    costs = [cmap.rect_cost(*r) / 1e6 for r in rects]
    order = sorted(range(len(rects)), key=lambda i: -costs[i])  # Stable for equal costs.
    return [costs[i] for i in order], [rects[i] for i in order]


# ---- Report ---------------------------------------------------------------------------------


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", required=True, help="loadtest.py's --out folder")
    parser.add_argument("--plots", required=True, help="folder for the PNG plots and CSVs")
    parser.add_argument("--report", help="markdown report to write")
    parser.add_argument("--notes", help="markdown inserted after the report's header")
    parser.add_argument("--cores", type=int, default=0,
                        help="CPUs of the measured machine (default: from matrix.json)")
    parser.add_argument("--extrapolate", action="store_true",
                        help="simulate 64, 256 and 1,000 workers at 1-100 ms")
    parser.add_argument("--also", action="append", default=[], metavar="TITLE=DIR",
                        help="another load test's runs (its own matrix, run side by side): a "
                             "section of medians per tile size, auto against the best fixed "
                             "size, and its pixel digests")
    args = parser.parse_args()

    runs_dir = Path(args.runs)
    matrix = json.loads((runs_dir / "matrix.json").read_text())
    cores = args.cores or matrix["cpu_count"]
    THREADS[0] = matrix["threads"]
    rows = load_runs(runs_dir / "runs.csv")
    if not rows:
        print("analyze: no successful runs", file=sys.stderr)
        return 1
    plots = Path(args.plots)
    plots.mkdir(parents=True, exist_ok=True)
    cells = medians(rows)
    maps = load_cost_maps(runs_dir / "tiles.csv.gz", rows)
    # The cost maps hold each small tile's render time, its fixed part included; the simulation
    # adds that part once per tile of whatever size.
    worker_per_tile = {}
    pixel_maps = {}
    for scene, cmap in maps.items():
        worker_per_tile[scene] = worker_overhead_per_tile(rows, scene)
        pixel_maps[scene] = CostMap(cmap.width, cmap.height, cmap.block, [])
        pixel_maps[scene].set_grid(np.maximum(cmap.grid - worker_per_tile[scene] * 1e6, 0.0))
        pixel_maps[scene].per_tile_s = worker_per_tile[scene]
    params = fit_model(cells, pixel_maps, cores)

    # Determinism: one pixel digest per scene (and precision), whatever the tile size.
    digests = defaultdict(set)
    for r in rows:
        digests[(r["scene"], r["precision"])].add(r["image_sha1"])
    deterministic = all(len(v) == 1 for v in digests.values())

    # Per cell: measured optimum, model optimum, auto.
    summary = []
    by_cell = defaultdict(dict)
    for (cell, label), m in cells.items():
        by_cell[cell][label] = m
    for cell in sorted(by_cell):
        scene, workers, jobs, latency, bandwidth, precision = cell
        labels = by_cell[cell]
        fixed = {k: v for k, v in labels.items() if k != "auto"}
        if not fixed:
            continue
        best_label = min(fixed, key=lambda k: fixed[k]["wall_s"])
        best = fixed[best_label]["wall_s"]
        entry = {"scene": scene, "workers": workers, "jobs": jobs, "latency_ms": latency,
                 "bandwidth_mbit": bandwidth, "precision": precision,
                 "best_fixed": best_label, "best_fixed_s": best}
        cmap = pixel_maps.get(scene)
        prm = params.get((latency, bandwidth))
        if cmap and prm:
            sizes = candidate_sizes(cmap)
            predicted = {s: predict(cmap, s, workers, jobs, THREADS[0], cores, prm)
                         for s in sizes}
            s_model = min(predicted, key=predicted.get)
            best_value = tile_value(best_label, cmap.width, cmap.height)
            entry["model_optimum"] = s_model
            entry["model_ratio"] = max(s_model, best_value) / min(s_model, best_value)
            entry["model_s_at_best"] = predict(cmap, best_value, workers, jobs, THREADS[0],
                                               cores, prm)
            # The measured size nearest the model's choice (in log scale), and its time.
            nearest = min(fixed, key=lambda k: abs(math.log(
                tile_value(k, cmap.width, cmap.height) / s_model)))
            entry["model_choice_vs_best"] = fixed[nearest]["wall_s"] / best
        entry["spread"] = statistics.median(v["spread"] for v in fixed.values())
        if "auto" in labels:
            entry["auto_held_out"] = held_out_ratio(rows, cell, "auto")
            entry["auto_s"] = labels["auto"]["wall_s"]
            entry["auto_tiles"] = labels["auto"]["tiles_auto"]
            entry["auto_vs_best"] = labels["auto"]["wall_s"] / best
        default = fixed.get("32")
        if default:
            entry["default32_vs_best"] = default["wall_s"] / best
            entry["default32_held_out"] = held_out_ratio(rows, cell, "32")
        summary.append(entry)

    # Simulation, checked against the measured cells.
    validation = []
    # The coordinator's CPU per tile and per job: a straight line through every run's CPU
    # time against its tile count (the intercept is the job's own work: upload, encode).
    xs = np.array([[1.0, r["tiles_dispatched"]] for r in rows])
    ys = np.array([r["coordinator_cpu_s"] for r in rows])
    coordinator_per_job, coordinator_per_tile = (float(v) for v in
                                                 least_squares_nonnegative(xs, ys))
    edges = load_edges(runs_dir / "tiles.csv.gz", rows)
    for (cell, label), m in sorted(cells.items(), key=lambda kv: str(kv[0])):
        scene, workers, jobs, latency, bandwidth, precision = cell
        if label == "auto" or scene not in maps or jobs != 1:
            continue
        cmap = maps[scene]
        prm = params.get((latency, bandwidth))
        size = tile_value(label, cmap.width, cmap.height)
        costs, rects = tile_costs_in_order(pixel_maps[scene], size)
        bytes_per_px = 8 if precision == "float16" else 16
        tile_bytes = [(r[2] - r[0]) * (r[3] - r[1]) * bytes_per_px for r in rects]
        sim = Simulation(costs, tile_bytes, workers, THREADS[0], cores, latency / 1000.0,
                         bandwidth * 1e6 / 8, coordinator_per_tile, worker_per_tile[scene])
        result = sim.run()
        # The job's own start (submit to first assignment) and end (last tile to the encoded
        # image) as measured: the simulation covers the tiles in between.
        start_s, end_s = edges.get(cell_key_r0(cell, label), (0.0, 0.0))
        simulated = start_s + result["wall_s"] + end_s
        validation.append({"scene": scene, "workers": workers, "latency_ms": latency,
                           "tile": label, "measured_s": m["wall_s"], "simulated_s": simulated,
                           "error": simulated / m["wall_s"] - 1})

    extrapolation = []
    if args.extrapolate and maps:
        # A 4K frame of the uneven scene's cost, 40x the work per pixel (a production frame),
        # on workers with one core each.
        scene = "uneven" if "uneven" in maps else sorted(maps)[0]
        cmap = maps[scene]
        scale = 3840 // cmap.width if cmap.width * 9 == cmap.height * 16 else 0
        if scale * cmap.width != 3840:
            raise SystemExit("analyze: --extrapolate needs a 16:9 image that divides 3840")
        big = CostMap(3840, 2160, cmap.block * scale, [])
        pixel_grid = np.maximum(cmap.grid - worker_per_tile[scene] * 1e6, 0.0)
        big.grid = pixel_grid * scale * scale * 40.0
        big.total_us = float(big.grid.sum())
        big.set_grid(big.grid)
        for workers in (64, 256, 1000):
            for latency in (1, 10, 50, 100):
                auto = auto_tile_size(big.width, big.height, workers)
                layouts = [(str(size), size, tile_costs_in_order(big, size))
                           for size in (16, 32, 64, 128, 256)]
                layouts += [
                    (f"auto ({auto})", auto, tile_costs_in_order(big, auto)),
                    (f"auto ({auto}), costliest first", auto,
                     cost_aware_tiles(big, auto, workers, split=False)),
                    (f"auto ({auto}), --tile-costs", auto,
                     cost_aware_tiles(big, auto, workers, split=True))]
                for label, size, (costs, rects) in layouts:
                    tile_bytes = [(r[2] - r[0]) * (r[3] - r[1]) * 8 for r in rects]
                    # 1 Gbit/s per worker, 10 Gbit/s into the coordinator.
                    sim = Simulation(costs, tile_bytes, workers, 1, workers, latency / 1000.0,
                                     125e6, coordinator_per_tile, worker_per_tile[scene],
                                     coordinator_bytes_per_s=1.25e9)
                    result = sim.run()
                    ideal = big.total_us / 1e6 / workers
                    extrapolation.append({"workers": workers, "latency_ms": latency,
                                          "tile": label, "size": size, "tiles": len(costs),
                                          "policy": not label.isdigit(),
                                          "simulated_s": result["wall_s"], "ideal_s": ideal,
                                          "efficiency": ideal / result["wall_s"],
                                          "coordinator_busy": result["coordinator_busy"]})

    # ---- CSVs ----
    with open(plots / "loadtest_cells.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["scene", "workers", "jobs", "latency_ms", "bandwidth_mbit", "precision",
                         "tile", "runs", "tiles", "wall_s", "tail_s", "first_tile_s",
                         "worker_busy_fraction", "tile_latency_p50_ms", "tile_latency_p99_ms",
                         "coordinator_cpu_s", "tiles_duplicated"])
        for (cell, label), m in sorted(cells.items(), key=lambda kv: str(kv[0])):
            writer.writerow(list(cell) + [label, m["runs"], m["tiles"], f"{m['wall_s']:.4f}",
                                          f"{m['tail_s']:.4f}", f"{m['first_tile_s']:.4f}",
                                          f"{m['worker_busy_fraction']:.3f}",
                                          f"{m['tile_latency_p50_ms']:.2f}",
                                          f"{m['tile_latency_p99_ms']:.2f}",
                                          f"{m['coordinator_cpu_s']:.3f}",
                                          m["tiles_duplicated"]])
    (plots / "loadtest_model.json").write_text(json.dumps(
        {f"latency_{k[0]}ms_bandwidth_{k[1]}": v for k, v in params.items()}, indent=1) + "\n")

    # ---- Plots ----
    scenes = sorted({c[0] for c in by_cell})
    conditions = sorted({(c[3], c[4]) for c in by_cell})
    worker_counts = sorted({c[1] for c in by_cell})
    colours = plt.cm.viridis(np.linspace(0, 0.9, max(len(worker_counts), 1)))

    def x_of(label, width):
        return width if label == "whole" else int(label)

    width0 = rows[0]["width"]
    height0 = rows[0]["height"]
    for metric, ylabel, name in (("wall_s", "job wall time (s)", "time"),
                                 ("tail_s", "tail: last assignment to job end (s)", "tail"),
                                 ("worker_busy_fraction", "worker busy fraction", "busy")):
        fig, axes = plt.subplots(len(scenes), len(conditions), squeeze=False,
                                 figsize=(5 * len(conditions), 3.6 * len(scenes)))
        for i, scene in enumerate(scenes):
            for j, cond in enumerate(conditions):
                ax = axes[i][j]
                for wi, workers in enumerate(worker_counts):
                    cell = next((c for c in by_cell if c[0] == scene and c[1] == workers and
                                 (c[3], c[4]) == cond and c[2] == 1), None)
                    if cell is None:
                        continue
                    labels = sorted((k for k in by_cell[cell] if k != "auto"),
                                    key=lambda k: x_of(k, max(width0, height0)))
                    xs = [x_of(k, max(width0, height0)) for k in labels]
                    ys = [by_cell[cell][k][metric] for k in labels]
                    ax.plot(xs, ys, "o-", color=colours[wi], label=f"{workers} workers")
                    if metric == "wall_s" and "auto" in by_cell[cell]:
                        auto = by_cell[cell]["auto"]
                        ax.plot([math.sqrt(width0 * height0 / auto["tiles_auto"])],
                                [auto["wall_s"]], "*", color=colours[wi], markersize=12)
                    prm = params.get(cond)
                    if metric == "wall_s" and scene in maps and prm:
                        sizes = candidate_sizes(pixel_maps[scene])
                        ax.plot(sizes, [predict(pixel_maps[scene], s, workers, 1, THREADS[0], cores,
                                                prm) for s in sizes], "--", color=colours[wi],
                                alpha=0.6)
                ax.set_xscale("log", base=2)
                ax.set_xlabel("tile size (px; rightmost: whole image)")
                ax.set_ylabel(ylabel)
                ax.set_title(f"{scene}, {cond[0]} ms each way" +
                             (f", {cond[1]} Mbit/s" if cond[1] else ""))
                ax.grid(alpha=0.3)
                if i == 0 and j == 0:
                    ax.legend(fontsize=8)
        if metric == "wall_s":
            fig.suptitle("Job time against tile size (points: measured medians; dashed: cost "
                         "model; stars: the jobs that left the size to --default-tile auto)",
                         fontsize=10)
        fig.tight_layout()
        fig.savefig(plots / f"loadtest_{name}.png", dpi=90)
        plt.close(fig)

    if validation:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        xs = [v["measured_s"] for v in validation]
        ax.scatter(xs, [v["simulated_s"] for v in validation], s=12, label="simulation")
        model_pts = []
        for e in summary:
            if "model_s_at_best" in e:
                model_pts.append((e["best_fixed_s"], e["model_s_at_best"]))
        if model_pts:
            ax.scatter(*zip(*model_pts), s=14, marker="x", label="cost model (at best size)")
        lim = [min(xs) * 0.8, max(xs) * 1.2]
        ax.plot(lim, lim, "k--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("measured job time (s)")
        ax.set_ylabel("predicted job time (s)")
        ax.set_title("Model and simulation against measurement")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(plots / "loadtest_model.png", dpi=90)
        plt.close(fig)

    if extrapolation:
        fig, axes = plt.subplots(1, 3, figsize=(15, 3.8), squeeze=False)
        for k, workers in enumerate((64, 256, 1000)):
            ax = axes[0][k]
            for latency, colour in zip((1, 10, 50, 100), plt.cm.plasma(np.linspace(0, 0.8, 4))):
                pts = [e for e in extrapolation if e["workers"] == workers and
                       e["latency_ms"] == latency and not e["policy"]]
                ax.plot([e["size"] for e in pts], [e["efficiency"] for e in pts], "o-",
                        color=colour, label=f"{latency} ms")
                policies = [e for e in extrapolation if e["workers"] == workers and
                            e["latency_ms"] == latency and e["policy"]]
                if policies:  # --tile-costs (the last one), a star at its base size.
                    ax.plot([policies[-1]["size"]], [policies[-1]["efficiency"]], "*",
                            color=colour, markersize=12)
            ax.set_xscale("log", base=2)
            ax.set_ylim(0, 1.05)
            ax.set_xlabel("tile size (px)")
            ax.set_ylabel("parallel efficiency (ideal / simulated)")
            ax.set_title(f"{workers} workers, 4K frame (simulated; star: --tile-costs)",
                         fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(plots / "loadtest_extrapolation.png", dpi=90)
        plt.close(fig)

    # ---- Report ----
    extra_sections = []
    for item in args.also:
        title, _, folder = item.partition("=")
        if not folder:
            print(f"analyze: --also: '{item}' is not TITLE=DIR", file=sys.stderr)
            return 2
        extra_rows = load_runs(Path(folder) / "runs.csv")
        extra_matrix = json.loads((Path(folder) / "matrix.json").read_text())
        section, extra_ok = medians_section(title, extra_matrix, extra_rows)
        deterministic = deterministic and extra_ok
        extra_sections.append(section)
    if args.report:
        write_report(Path(args.report), Path(args.notes) if args.notes else None, matrix, rows,
                     summary, params, validation, extrapolation, deterministic, digests,
                     coordinator_per_tile, plots, cells, extra_sections)
    ok_model = all(e.get("model_ratio", 1) <= 2 for e in summary)
    ok_auto = all(e.get("auto_vs_best", 1) <= 1.10 for e in summary)
    print(f"analyze: {len(rows)} runs, {len(summary)} cells; deterministic={deterministic}; "
          f"model within 2x everywhere={ok_model}; auto within 10% everywhere={ok_auto}")
    return 0 if deterministic else 3


def medians_section(title: str, matrix: dict, rows: list[dict]) -> tuple[list[str], bool]:
    """A report section for another matrix: per cell, the median time of each tile size, auto
    against the best fixed size (plain and held out), and whether the pixels agreed."""
    cells = medians(rows)
    by_cell = defaultdict(dict)
    for (cell, label), m in cells.items():
        by_cell[cell][label] = m
    labels = sorted({k for c in by_cell.values() for k in c}, key=label_order)
    fixed_labels = [k for k in labels if k != "auto"]
    lines = [f"## {title}", "", f"`{matrix['command']}` ({len(rows)} runs, medians in seconds; "
             "latency each way, bandwidth per worker link and direction).", "",
             "| scene | workers | jobs | latency | bandwidth | precision | " +
             " | ".join(labels) + " | auto / best | auto / best, held out | MB to the "
             "coordinator |", "|---" * (len(labels) + 9) + "|"]
    held = []
    for cell in sorted(by_cell):
        scene, workers, jobs, latency, bandwidth, precision = cell
        c = by_cell[cell]
        fixed = {k: c[k]["wall_s"] for k in fixed_labels if k in c}
        best = min(fixed, key=fixed.get)
        ratio = c["auto"]["wall_s"] / fixed[best] if "auto" in c else float("nan")
        h = held_out_ratio(rows, cell, "auto")
        if not math.isnan(h):
            held.append(h)
        values = [(f"**{c[k]['wall_s']:.3f}**" if k == best else f"{c[k]['wall_s']:.3f}")
                  if k in c else "–" for k in labels]
        mb = statistics.median(m["bytes_to_coordinator"] for m in c.values()) / 1e6
        lines.append(f"| {scene} | {workers} | {jobs} | {latency} ms | "
                     f"{str(bandwidth) + ' Mbit/s' if bandwidth else 'none'} | {precision} | " +
                     " | ".join(values) + f" | {ratio:.3f} | {h:.3f} | {mb:.2f} |")
    digests = defaultdict(set)
    for r in rows:
        digests[(r["scene"], r["precision"])].add(r["image_sha1"])
    ok = all(len(v) == 1 for v in digests.values())
    lines += ["", ("One pixel digest per scene and precision over every run: " +
                   ", ".join(f"{k[0]} {k[1]} {next(iter(v))}" for k, v in sorted(digests.items()))
                   if ok else "**MORE THAN ONE pixel digest: a determinism failure.**")]
    if held:
        lines += ["", f"auto / best fixed, held out: at most **{max(held):.3f}**, geometric mean "
                  f"**{math.exp(statistics.mean(math.log(h) for h in held)):.3f}**, within "
                  f"10 % in {sum(h <= 1.10 for h in held)} of {len(held)} cells."]
        # The same test for every fixed size, as if it were the policy: how far apart sizes of
        # equal merit land in these runs, and which fixed default would have passed.
        per_label = []
        for label in fixed_labels:
            ratios = [held_out_ratio(rows, cell, label) for cell in sorted(by_cell)]
            ratios = [r for r in ratios if not math.isnan(r)]
            if ratios:
                per_label.append(f"{label} at most {max(ratios):.3f}, within 10 % in "
                                 f"{sum(r <= 1.10 for r in ratios)} of {len(ratios)}")
        lines += ["", "Each fixed size judged the same way: " + "; ".join(per_label) + "."]
    return lines + [""], ok


def write_report(path, notes, matrix, rows, summary, params, validation, extrapolation,
                 deterministic, digests, coordinator_per_tile, plots, cells, extra_sections=()):
    rel = lambda p: p.name  # noqa: E731 (plots sit next to the report)
    lines = ["# Load tests: tile size against workers, latency and scene cost", ""]
    dates = sorted(int(r["started_unix"]) for r in rows)
    import datetime
    when = datetime.datetime.fromtimestamp(dates[0], datetime.timezone.utc)
    lines += [f"- Command: `{matrix['command']}`, then `/usr/bin/python3 bench/loadtest/"
              "analyze.py` (see bench/README.md)",
              f"- Machine: {matrix['machine']}; tc netem: {matrix['netem_available']}",
              f"- Date: {when:%Y-%m-%d} (UTC), {len(rows)} runs; image "
              f"{matrix['settings']['width']}x{matrix['settings']['height']}, spp "
              f"{matrix['settings']['spp']}, {matrix['threads']} render thread per worker", ""]
    if notes and notes.exists():
        lines += [notes.read_text().rstrip(), ""]
    lines += ["## Same image for every tile size", "",
              "Pixel digests (oiiotool --hash) of every run, per scene and tile precision: " +
              ("one each, so every tile size, worker count, latency and policy gave the same "
               "bits." if deterministic else "**MORE THAN ONE: a determinism failure.**"), ""]
    for (scene, precision), d in sorted(digests.items()):
        lines.append(f"- {scene}, {precision}: {', '.join(sorted(d))}")
    lines += ["", "## Measured: job time per tile size (median of the runs, seconds)", "",
              "![job time against tile size](" + rel(plots / "loadtest_time.png") + ")", ""]
    by_cell = defaultdict(dict)
    for (cell, label), m in cells.items():
        by_cell[cell][label] = m
    labels_all = sorted({k for c in by_cell.values() for k in c if k != "auto"},
                        key=label_order)
    lines.append("| scene | workers | latency | " + " | ".join(labels_all) +
                 " | auto (tiles) | best fixed | auto / best | auto / best, held out | "
                 "model optimum (/ measured) | measured at model's choice / best | 32 / best | "
                 "32 / best, held out | spread |")
    lines.append("|---" * (len(labels_all) + 12) + "|")
    for e in summary:
        cell = (e["scene"], e["workers"], e["jobs"], e["latency_ms"], e["bandwidth_mbit"],
                e["precision"])
        vals = []
        for k in labels_all:
            m = by_cell[cell].get(k)
            text = f"{m['wall_s']:.3f}" if m else "–"
            if k == e["best_fixed"]:
                text = f"**{text}**"
            vals.append(text)
        auto = (f"{e['auto_s']:.3f} ({e['auto_tiles']:.0f})" if "auto_s" in e else "–")
        lines.append(f"| {e['scene']} | {e['workers']} | {e['latency_ms']} ms | " +
                     " | ".join(vals) + f" | {auto} | {e['best_fixed']} | " +
                     (f"{e['auto_vs_best']:.3f}" if "auto_vs_best" in e else "–") + " | " +
                     (f"{e['auto_held_out']:.3f}" if "auto_held_out" in e else "–") + " | " +
                     (f"{e['model_optimum']} ({e['model_ratio']:.2f}x)" if "model_optimum" in e
                      else "–") + " | " +
                     (f"{e['model_choice_vs_best']:.3f}" if "model_choice_vs_best" in e
                      else "–") + " | " +
                     (f"{e['default32_vs_best']:.3f}" if "default32_vs_best" in e else "–") +
                     " | " + (f"{e['default32_held_out']:.3f}" if "default32_held_out" in e
                              else "–") + f" | {e['spread'] * 100:.0f} % |")
    worst_auto = max((e.get("auto_vs_best", 0) for e in summary), default=0)
    held = [e["auto_held_out"] for e in summary if not math.isnan(e.get("auto_held_out",
                                                                             float("nan")))]
    held32 = [e["default32_held_out"] for e in summary
              if not math.isnan(e.get("default32_held_out", float("nan")))]
    worst_model = max((e.get("model_ratio", 0) for e in summary), default=0)
    lines += ["", f"Worst auto / best fixed: **{worst_auto:.3f}**; worst model optimum against "
              f"the measured one: **{worst_model:.2f}x**."]
    if held:
        lines += ["", f"Held out (best size picked on half the repeats, both timed on the other "
                  f"half): auto / best is at most **{max(held):.3f}**, geometric mean "
                  f"**{math.exp(statistics.mean(math.log(h) for h in held)):.3f}**, within 10 % "
                  f"in {sum(h <= 1.10 for h in held)} of {len(held)} cells" +
                  (f"; the default 32 at most {max(held32):.3f}, geometric mean "
                   f"{math.exp(statistics.mean(math.log(h) for h in held32)):.3f}, within 10 % "
                   f"in {sum(h <= 1.10 for h in held32)} of {len(held32)}" if held32 else "") +
                  "."]
    lines += ["",
              "## Tail, busy fraction, latency percentiles", "",
              "![tail](" + rel(plots / "loadtest_tail.png") + ")",
              "![busy](" + rel(plots / "loadtest_busy.png") + ")", "",
              "Per cell and tile size, medians (all columns in `loadtest_cells.csv`):", "",
              "| scene | workers | latency | tile | tiles | tail s | first tile s | busy | "
              "p50 ms | p99 ms | coord CPU s | duplicated |", "|---" * 12 + "|"]
    for (cell, label), m in sorted(cells.items(), key=lambda kv: (kv[0][0],
                                                                   label_order(kv[0][1]))):
        lines.append(f"| {cell[0]} | {cell[1]} | {cell[3]} ms | {label} | {m['tiles']} | "
                     f"{m['tail_s']:.3f} | {m['first_tile_s']:.3f} | "
                     f"{m['worker_busy_fraction']:.2f} | {m['tile_latency_p50_ms']:.1f} | "
                     f"{m['tile_latency_p99_ms']:.1f} | {m['coordinator_cpu_s']:.2f} | "
                     f"{m['tiles_duplicated']:.0f} |")
    lines += ["", "## Cost model", "",
              "Fitted per network condition over both scenes and every worker count "
              "(`loadtest_model.json`):", "",
              "| latency each way | c_tile (ms per tile) | t0 (s) | cells | rms residual (s) |",
              "|---|---|---|---|---|"]
    for cond, p in sorted(params.items()):
        lines.append(f"| {cond[0]} ms" + (f", {cond[1]} Mbit/s" if cond[1] else "") +
                     f" | {p['c_tile_s'] * 1e3:.3f} | {p['t0_s']:.3f} | {p['cells']} | "
                     f"{p['rms_residual_s']:.3f} |")
    lines += ["", "![model and simulation against measurement](" +
              rel(plots / "loadtest_model.png") + ")", ""]
    if validation:
        errors = sorted(abs(v["error"]) for v in validation)
        lines += ["## Simulation checked against the runs", "",
                  f"{len(validation)} cells (1 job each): median |error| "
                  f"{statistics.median(errors) * 100:.1f} %, 90th percentile "
                  f"{errors[int(0.9 * (len(errors) - 1))] * 100:.1f} %, worst "
                  f"{errors[-1] * 100:.1f} %. Coordinator cost per tile, from its CPU time: "
                  f"{coordinator_per_tile * 1e6:.0f} µs.", ""]
        by_w = defaultdict(list)
        for v in validation:
            by_w[(v["workers"], v["latency_ms"])].append(abs(v["error"]))
        lines += ["| workers | latency | median abs error | worst |", "|---|---|---|---|"]
        for k in sorted(by_w):
            lines.append(f"| {k[0]} | {k[1]} ms | {statistics.median(by_w[k]) * 100:.1f} % | "
                         f"{max(by_w[k]) * 100:.1f} % |")
        lines.append("")
    if extrapolation:
        lines += ["## Past this machine (simulated)", "",
                  "![extrapolation](" + rel(plots / "loadtest_extrapolation.png") + ")", "",
                  "The row \"auto (N)\" is the coordinator's rule at that thread count for "
                  "the first job of a scene. The two rows after it use the tile costs of a "
                  "previous job of the same scene (here exactly this frame's, so a bound): "
                  "auto's tiles with the costliest first (not built), and then what "
                  "`--tile-costs on` (the default) does, every tile that costs more than an "
                  "eighth of one thread's share of the frame also split into quarters, down "
                  "to 8 px. "
                  "\"vs best fixed\" is the simulated time over the best fixed size's.", "",
                  "| workers | latency | tile | tiles | simulated s | ideal s | efficiency | "
                  "vs best fixed | coordinator busy |", "|---|---|---|---|---|---|---|---|---|"]
        for e in extrapolation:
            best = min(o["simulated_s"] for o in extrapolation if not o["policy"] and
                       o["workers"] == e["workers"] and o["latency_ms"] == e["latency_ms"])
            lines.append(f"| {e['workers']} | {e['latency_ms']} ms | {e['tile']} | {e['tiles']} "
                         f"| {e['simulated_s']:.3f} | {e['ideal_s']:.3f} | "
                         f"{e['efficiency']:.2f} | {e['simulated_s'] / best:.2f} | "
                         f"{e['coordinator_busy']:.2f} |")
        lines.append("")
    for section in extra_sections:
        lines += section
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
