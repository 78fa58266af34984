#!/usr/bin/env python3
"""tilecast load test: a matrix of tile sizes x worker counts x concurrent jobs x scenes x
network conditions x tile precision, run against real coordinator and worker processes.

    /usr/bin/python3 bench/loadtest/loadtest.py --build build --out OUT_DIR [matrix options]

Each run submits the cell's jobs with the `tilecast` CLI, waits for them, and reads what
happened from the coordinator's tile trace (--tile-trace: one line per accepted tile) and its
Prometheus counters. One row per run goes to OUT_DIR/runs.csv; the tiles of each cell's first
repeat go to OUT_DIR/tiles.csv.gz (what bench/loadtest/analyze.py fits its cost model and drives
its simulation with). The run order is shuffled from --seed; a run whose key is already in
runs.csv is skipped, so an interrupted load test resumes where it stopped. The whole test stops
by itself at --budget-s (no new run starts after it) and every wait in it is bounded.

Network conditions: each worker reaches the coordinator through a link emulator of its own when
the cell's latency or bandwidth is not zero (see link.py: delay each way, serialisation at the
bandwidth cap). tc netem would be the kernel's way; `probe_netem()` reports whether this kernel
has it, and the report says which one a run used (column `link`).
"""

from __future__ import annotations

import argparse
import csv
import gzip
import itertools
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import link  # noqa: E402  (the link emulator next to this file)

HERE = Path(__file__).resolve().parent
SOURCE_ROOT = HERE.parent.parent

RUN_COLUMNS = [
    "key", "scene", "width", "height", "spp", "policy", "tile_size", "tiles", "workers",
    "threads_per_worker", "jobs", "latency_ms", "bandwidth_mbit", "link", "precision", "repeat",
    "status", "wall_s", "mpix_per_s", "tiles_per_s", "tile_latency_p50_ms", "tile_latency_p95_ms",
    "tile_latency_p99_ms", "first_tile_s", "tail_s", "last_vs_median", "worker_busy_fraction",
    "render_s", "coordinator_cpu_s", "worker_cpu_s", "bytes_to_coordinator", "bytes_on_wire",
    "tiles_dispatched", "tiles_duplicated", "duplicate_results", "tiles_reissued",
    "image_sha1", "started_unix"]
TILE_COLUMNS = ["key", "job", "tile", "x0", "y0", "x1", "y1", "worker", "assigned_ms",
                "accepted_ms", "render_us", "bytes"]


def fail(message: str) -> None:
    print(f"loadtest: {message}", file=sys.stderr)
    sys.exit(2)


def int_list(text: str, name: str, allow_whole: bool = False) -> list:
    values = []
    for item in text.split(","):
        item = item.strip()
        if allow_whole and item == "whole":
            values.append("whole")
            continue
        try:
            value = int(item)
        except ValueError:
            fail(f"--{name}: '{item}' is not an integer" + (" or 'whole'" if allow_whole else ""))
        if value < 0 or (value == 0 and name not in ("latency-ms", "bandwidth-mbit")):
            fail(f"--{name}: {value} is out of range")
        values.append(value)
    if not values:
        fail(f"--{name}: empty list")
    return values


@dataclass(frozen=True)
class Cell:
    scene: str
    policy: str  # "fixed" (tile_size) or "auto" (tile size 0: the farm runs --default-tile auto).
    tile: object  # int, "whole", or "auto".
    workers: int
    jobs: int
    latency_ms: int
    bandwidth_mbit: int
    precision: str

    def farm(self) -> tuple:
        return (self.workers, self.latency_ms, self.bandwidth_mbit)

    def key(self, repeat: int) -> str:
        return (f"{self.scene}|{self.tile}|w{self.workers}|j{self.jobs}|l{self.latency_ms}|"
                f"b{self.bandwidth_mbit}|{self.precision}|r{repeat}")


def parse_metrics(text: str) -> dict:
    """The unlabelled samples of a Prometheus text page, by name."""
    values = {}
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        match = re.match(r"^([a-zA-Z_:][a-zA-Z0-9_:]*)\s+(\S+)$", line)
        if match:
            values[match.group(1)] = float(match.group(2))
    return values


def metrics_text(port: int) -> str:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=10) as response:
        return response.read().decode()


def scrape(port: int) -> dict:
    return parse_metrics(metrics_text(port))


def cpu_seconds(pid: int) -> float:
    """utime + stime of a live process, in seconds."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_for_file(path: Path, timeout_s: float, process: subprocess.Popen, what: str) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().strip():
            return path.read_text().strip()
        if process.poll() is not None:
            raise RuntimeError(f"{what} exited with {process.returncode} before it was ready")
        time.sleep(0.02)
    raise RuntimeError(f"{what}: no {path.name} after {timeout_s:.0f} s")


def pixel_digest(image: Path) -> str:
    """SHA-1 of the pixels alone, as oiiotool computes it: the files themselves differ between
    identical renders (OpenEXR's DateTime attribute)."""
    result = subprocess.run(["oiiotool", "--hash", str(image)], capture_output=True, text=True,
                            timeout=60)
    match = re.search(r"SHA-1: ([0-9A-F]{40})", result.stdout)
    if result.returncode != 0 or not match:
        raise RuntimeError(f"oiiotool --hash {image}: {result.stderr.strip()[-200:]}")
    return match.group(1).lower()


def percentile(sorted_values: list, q: float) -> float:
    if not sorted_values:
        return float("nan")
    rank = q * (len(sorted_values) - 1)
    low = int(rank)
    high = min(low + 1, len(sorted_values) - 1)
    return sorted_values[low] + (sorted_values[high] - sorted_values[low]) * (rank - low)


class Farm:
    """A coordinator and N single-thread workers on 127.0.0.1, each worker behind its own link
    emulator when the cell asks for latency or a bandwidth cap."""

    def __init__(self, build: Path, workers: int, latency_ms: int, bandwidth_mbit: int,
                 threads: int, work_dir: Path):
        self.processes: list[subprocess.Popen] = []
        self.links = None
        try:
            self._start(build, workers, latency_ms, bandwidth_mbit, threads, work_dir)
        except BaseException:
            self.close()
            raise

    def _start(self, build: Path, workers: int, latency_ms: int, bandwidth_mbit: int,
               threads: int, work_dir: Path) -> None:
        self.dir = work_dir
        self.dir.mkdir(parents=True, exist_ok=True)
        self.trace = self.dir / "tiles.jsonl"
        self.trace_offset = 0
        self.link_kind = "direct" if latency_ms == 0 and bandwidth_mbit == 0 else "emulated"
        with open(self.dir / "coordinator.log", "w") as log:
            self.coordinator = subprocess.Popen(
                [str(build / "server/tilecast-coordinator"), "--listen", "127.0.0.1:0",
                 "--port-file", str(self.dir / "port"), "--insecure-plaintext", "--no-auth",
                 "--data-dir", str(self.dir / "data"), "--metrics-listen", "127.0.0.1:0",
                 "--metrics-port-file", str(self.dir / "metrics_port"), "--tile-trace",
                 str(self.trace), "--retain-jobs", "20", "--default-tile", "auto",
                 "--log-level", "warn"],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.processes.append(self.coordinator)
        self.metrics_port = int(wait_for_file(self.dir / "metrics_port", 15, self.coordinator,
                                              "tilecast-coordinator"))
        self.port = int(wait_for_file(self.dir / "port", 15, self.coordinator,
                                      "tilecast-coordinator"))
        self.address = f"127.0.0.1:{self.port}"
        worker_targets = [self.address] * workers
        if self.link_kind == "emulated":
            self.links = link.LinkEmulator(("127.0.0.1", self.port), latency_ms / 1000.0,
                                           bandwidth_mbit * 1e6 / 8 if bandwidth_mbit else 0.0)
            worker_targets = [f"127.0.0.1:{self.links.add_link()}" for _ in range(workers)]
        self.worker_processes = []
        for i, target in enumerate(worker_targets):
            with open(self.dir / f"worker-{i}.log", "w") as log:
                process = subprocess.Popen(
                    [str(build / "worker/tilecast-worker"), "--coordinator", target,
                     "--insecure-plaintext", "--threads", str(threads), "--name", f"load-{i}",
                     # Inside the farm's folder, which the tool removes: a worker killed
                     # with SIGKILL does not remove its own.
                     "--cache-dir", str(self.dir / f"worker-{i}-cache"), "--log-level", "warn"],
                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            self.processes.append(process)
            self.worker_processes.append(process)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.registered_workers() >= workers:
                return
            for process in self.processes:
                if process.poll() is not None:
                    raise RuntimeError(f"a farm process exited with {process.returncode}; logs "
                                       f"in {self.dir}")
            time.sleep(0.05)
        raise RuntimeError(f"only {self.registered_workers()} of {workers} workers registered "
                           f"within 30 s; logs in {self.dir}")

    def registered_workers(self) -> int:
        """The sum of tilecast_workers{state=...}: idle, busy and draining."""
        return sum(int(float(line.split()[-1])) for line in
                   metrics_text(self.metrics_port).splitlines()
                   if line.startswith("tilecast_workers{"))

    def new_trace_lines(self) -> list[dict]:
        with open(self.trace, "rb") as f:
            f.seek(self.trace_offset)
            data = f.read()
        end = data.rfind(b"\n") + 1
        self.trace_offset += end
        return [json.loads(line) for line in data[:end].splitlines() if line.strip()]

    def wire_bytes(self) -> int:
        return self.links.bytes_forwarded() if self.links else 0

    def close(self) -> None:
        for process in reversed(self.processes):
            if process.poll() is None:
                process.send_signal(signal.SIGKILL)
        for process in self.processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        if self.links:
            self.links.close()


def submit_jobs(build: Path, farm: Farm, scene: Path, cell: Cell, settings: dict, out_dir: Path,
                timeout_s: float) -> tuple[list[str], list[Path]]:
    """Submits the cell's jobs at once and waits for each; returns job ids and image files."""
    processes = []
    images = []
    for j in range(cell.jobs):
        image = out_dir / f"image-{j}.exr"
        images.append(image)
        command = [str(build / "client/tilecast"), "submit", str(scene), "--coordinator",
                   farm.address, "--insecure-plaintext", "--size",
                   f"{settings['width']}x{settings['height']}", "--spp", str(settings["spp"]),
                   "--tile-precision", cell.precision, "-o", str(image), "--timeout",
                   str(int(timeout_s))]
        if cell.policy == "fixed":
            tile = (max(settings["width"], settings["height"]) if cell.tile == "whole"
                    else cell.tile)
            command += ["--tile", str(tile)]
        processes.append(subprocess.Popen(command, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True))
    job_ids = []
    errors = []
    for process in processes:
        try:
            stdout, stderr = process.communicate(timeout=timeout_s + 30)
        except subprocess.TimeoutExpired:
            process.kill()
            stdout, stderr = process.communicate()
            errors.append("timed out")
            continue
        found = re.findall(r"job-[0-9a-f]{32}", stdout + stderr)
        if process.returncode != 0 or not found:
            errors.append(f"exit {process.returncode}: {stderr.strip()[-300:]}")
            continue
        job_ids.append(found[0])
    if errors:
        raise RuntimeError("; ".join(errors))
    return job_ids, images


def summarize(cell: Cell, settings: dict, threads: int, trace: list[dict], job_ids: list[str],
              before: dict, after: dict, cpu: dict, images: list[Path]) -> tuple[dict, list]:
    jobs = {e["job"]: e for e in trace if e["event"] == "job" and e["job"] in job_ids}
    tiles = [e for e in trace if e["event"] == "tile" and e["job"] in job_ids]
    if len(jobs) != len(job_ids) or any(j["state"] != "COMPLETED" for j in jobs.values()):
        raise RuntimeError(f"jobs did not all complete: {[j['state'] for j in jobs.values()]}")
    created = min(j["created_us"] for j in jobs.values())
    ended = max(j["ended_us"] for j in jobs.values())
    wall_s = (ended - created) / 1e6
    latencies = sorted((t["accepted_us"] - t["assigned_us"]) / 1e3 for t in tiles)
    first_tile_s = (min(t["accepted_us"] for t in tiles) - created) / 1e6
    last_assignment = max(t["assigned_us"] for t in tiles)
    tail_s = (ended - last_assignment) / 1e6
    last_tile = max(tiles, key=lambda t: t["accepted_us"])
    median_latency = percentile(latencies, 0.5)
    last_vs_median = ((last_tile["accepted_us"] - last_tile["assigned_us"]) / 1e3 /
                      median_latency if median_latency > 0 else float("nan"))
    render_s = sum(t["render_us"] for t in tiles) / 1e6
    pixels = settings["width"] * settings["height"] * cell.jobs

    def delta(name: str) -> int:
        return int(after.get(name, 0) - before.get(name, 0))

    digests = sorted({pixel_digest(p) for p in images})
    tile_count = sum(j["tiles_total"] for j in jobs.values())
    row = {
        "wall_s": f"{wall_s:.4f}",
        "mpix_per_s": f"{pixels / wall_s / 1e6:.4f}",
        "tiles": tile_count,
        "tiles_per_s": f"{tile_count / wall_s:.2f}",
        "tile_latency_p50_ms": f"{median_latency:.3f}",
        "tile_latency_p95_ms": f"{percentile(latencies, 0.95):.3f}",
        "tile_latency_p99_ms": f"{percentile(latencies, 0.99):.3f}",
        "first_tile_s": f"{first_tile_s:.4f}",
        "tail_s": f"{tail_s:.4f}",
        "last_vs_median": f"{last_vs_median:.3f}",
        "worker_busy_fraction": f"{render_s / (wall_s * cell.workers * threads):.4f}",
        "render_s": f"{render_s:.4f}",
        "coordinator_cpu_s": f"{cpu['coordinator']:.3f}",
        "worker_cpu_s": f"{cpu['workers']:.3f}",
        "bytes_to_coordinator": delta("tilecast_bytes_received_total"),
        "bytes_on_wire": cpu["wire"],
        "tiles_dispatched": delta("tilecast_tiles_dispatched_total"),
        "tiles_duplicated": delta("tilecast_tiles_duplicated_total"),
        "duplicate_results": delta("tilecast_duplicate_results_total"),
        "tiles_reissued": delta("tilecast_tiles_requeued_total"),
        "image_sha1": digests[0] if len(digests) == 1 else "MISMATCH:" + ",".join(digests),
    }
    tile_rows = [[t["job"], t["tile"], t["x0"], t["y0"], t["x1"], t["y1"], t["worker"],
                  f"{(t['assigned_us'] - created) / 1e3:.3f}",
                  f"{(t['accepted_us'] - created) / 1e3:.3f}", t["render_us"], t["bytes"]]
                 for t in tiles]
    return row, tile_rows


def progress(done: int, total: int, started: float, skipped: int, label: str) -> None:
    elapsed = time.monotonic() - started
    ran = done - skipped
    eta = elapsed / ran * (total - done) if ran else float("nan")
    width = 30
    filled = int(width * done / total) if total else width
    eta_text = "--:--" if eta != eta else f"{int(eta // 60)}:{int(eta % 60):02d}"
    line = (f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs  "
            f"elapsed {int(elapsed // 60)}:{int(elapsed % 60):02d}  eta {eta_text}  {label[:40]}")
    if sys.stderr.isatty():
        print(line.ljust(110), end="", file=sys.stderr, flush=True)
    else:
        print(line.strip(), file=sys.stderr, flush=True)


def raise_interrupt(*_) -> None:
    raise KeyboardInterrupt


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--build", default=str(SOURCE_ROOT / "build"),
                        help="build folder with client/tilecast, server/tilecast-coordinator, "
                             "worker/tilecast-worker")
    parser.add_argument("--out", required=True, help="folder for runs.csv and tiles.csv.gz")
    parser.add_argument("--scenes", default="even,uneven",
                        help="names in bench/loadtest/scenes (NAME.json) or paths to scene files")
    parser.add_argument("--tile-sizes", default="8,16,32,64,128,256,whole",
                        help="pixels per tile side, 1..512 or 'whole' (one tile: the image)")
    parser.add_argument("--auto", action="store_true",
                        help="also run each cell with the coordinator's default tile size "
                             "(the job leaves tile_size at 0)")
    parser.add_argument("--workers", default="1,2,4,8", help="worker processes per farm")
    parser.add_argument("--threads", type=int, default=1, help="render threads per worker")
    parser.add_argument("--jobs", default="1", help="jobs submitted at once per run")
    parser.add_argument("--latency-ms", default="0,10",
                        help="one-way delay added on each worker's link, ms (round trip: 2x)")
    parser.add_argument("--bandwidth-mbit", default="0",
                        help="bandwidth cap per worker link and direction, Mbit/s (0: none)")
    parser.add_argument("--precision", default="float16", help="tile precision: float16,float32")
    parser.add_argument("--size", default="640x360", help="image WxH")
    parser.add_argument("--spp", type=int, default=2, help="samples per pixel")
    parser.add_argument("--repeats", type=int, default=3, help="runs per cell")
    parser.add_argument("--seed", type=int, default=1, help="shuffles the run order")
    parser.add_argument("--budget-s", type=float, default=1800,
                        help="no run starts after this many seconds; rerun to resume")
    parser.add_argument("--job-timeout-s", type=float, default=300, help="per run")
    args = parser.parse_args()

    # SIGTERM (a timeout, a CI runner) unwinds like Ctrl-C, so the farm's processes, which run in
    # sessions of their own, are killed by the `finally` blocks below rather than left behind.
    signal.signal(signal.SIGTERM, raise_interrupt)
    build = Path(args.build).resolve()
    for binary in ("client/tilecast", "server/tilecast-coordinator", "worker/tilecast-worker"):
        if not (build / binary).is_file():
            fail(f"--build: {build / binary} does not exist (build first: bash deploy/build.sh)")
    size = re.fullmatch(r"(\d+)x(\d+)", args.size)
    if not size or int(size.group(1)) < 1 or int(size.group(2)) < 1:
        fail(f"--size: '{args.size}' is not WxH with positive W and H")
    settings = {"width": int(size.group(1)), "height": int(size.group(2)), "spp": args.spp}
    if args.spp < 1:
        fail("--spp: must be >= 1")
    if args.repeats < 1:
        fail("--repeats: must be >= 1")
    tile_sizes = int_list(args.tile_sizes, "tile-sizes", allow_whole=True)
    for t in tile_sizes:
        if t != "whole" and not 1 <= t <= 512:
            fail(f"--tile-sizes: {t} is outside 1..512")
    workers = int_list(args.workers, "workers")
    jobs = int_list(args.jobs, "jobs")
    latencies = int_list(args.latency_ms, "latency-ms")
    bandwidths = int_list(args.bandwidth_mbit, "bandwidth-mbit")
    precisions = [p.strip() for p in args.precision.split(",")]
    for p in precisions:
        if p not in ("float16", "float32"):
            fail(f"--precision: '{p}' is not float16 or float32")
    scenes = {}
    for name in args.scenes.split(","):
        path = Path(name) if name.endswith(".json") else HERE / "scenes" / f"{name}.json"
        if not path.is_file():
            fail(f"--scenes: no scene file {path}")
        scenes[path.stem] = path.resolve()

    cells = [Cell(s, "fixed", t, w, j, l, b, p) for s, t, w, j, l, b, p in itertools.product(
        scenes, tile_sizes, workers, jobs, latencies, bandwidths, precisions)]
    if args.auto:
        cells += [Cell(s, "auto", "auto", w, j, l, b, p) for s, w, j, l, b, p in
                  itertools.product(scenes, workers, jobs, latencies, bandwidths, precisions)]
    runs = [(cell, r) for cell in cells for r in range(args.repeats)]
    # One farm per (workers, latency, bandwidth); inside a farm the runs are shuffled so that a
    # drift of the machine's speed spreads over every tile size instead of biasing some.
    rng = random.Random(args.seed)
    by_farm: dict = {}
    for cell, r in runs:
        by_farm.setdefault(cell.farm(), []).append((cell, r))
    farm_order = sorted(by_farm)
    rng.shuffle(farm_order)
    for key in farm_order:
        rng.shuffle(by_farm[key])

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs_csv = out / "runs.csv"
    done_keys = set()
    if runs_csv.exists():
        with open(runs_csv) as f:
            done_keys = {row["key"] for row in csv.DictReader(f) if row["status"] == "ok"}
    else:
        with open(runs_csv, "w", newline="") as f:
            csv.writer(f).writerow(RUN_COLUMNS)
    tiles_path = out / "tiles.csv.gz"
    if not tiles_path.exists():
        with gzip.open(tiles_path, "wt", newline="") as f:
            csv.writer(f).writerow(TILE_COLUMNS)
    (out / "matrix.json").write_text(json.dumps(
        {"command": " ".join(sys.argv), "settings": settings, "threads": args.threads,
         "netem_available": link.probe_netem(), "cpu_count": os.cpu_count(),
         "machine": link.machine_description()}, indent=1) + "\n")

    total = len(runs)
    skipped = sum(1 for cell, r in runs if cell.key(r) in done_keys)
    started = time.monotonic()
    done = skipped
    failures = 0
    work_root = Path(tempfile.mkdtemp(prefix="tilecast-loadtest-"))
    try:
        for farm_key in farm_order:
            pending = [(c, r) for c, r in by_farm[farm_key] if c.key(r) not in done_keys]
            if not pending:
                continue
            if time.monotonic() - started > args.budget_s:
                break
            n_workers, latency_ms, bandwidth = farm_key
            farm = Farm(build, n_workers, latency_ms, bandwidth, args.threads,
                        work_root / f"farm-w{n_workers}-l{latency_ms}-b{bandwidth}")
            try:
                # Warm-up: every worker loads every scene once, outside the measured runs.
                for scene in scenes.values():
                    warm = Cell(scene.stem, "fixed", 16, n_workers, 1, latency_ms, bandwidth,
                                precisions[0])
                    submit_jobs(build, farm, scene, warm, settings, work_root, args.job_timeout_s)
                farm.new_trace_lines()
                for cell, repeat in pending:
                    if time.monotonic() - started > args.budget_s:
                        break
                    progress(done, total, started, skipped, cell.key(repeat))
                    run_dir = work_root / "run"
                    shutil.rmtree(run_dir, ignore_errors=True)
                    run_dir.mkdir()
                    before = scrape(farm.metrics_port)
                    cpu0 = cpu_seconds(farm.coordinator.pid)
                    wcpu0 = sum(cpu_seconds(p.pid) for p in farm.worker_processes)
                    wire0 = farm.wire_bytes()
                    start_unix = time.time()
                    row = {"key": cell.key(repeat), "scene": cell.scene,
                           "width": settings["width"], "height": settings["height"],
                           "spp": settings["spp"], "policy": cell.policy,
                           "tile_size": cell.tile, "workers": cell.workers,
                           "threads_per_worker": args.threads, "jobs": cell.jobs,
                           "latency_ms": cell.latency_ms, "bandwidth_mbit": cell.bandwidth_mbit,
                           "link": farm.link_kind, "precision": cell.precision,
                           "repeat": repeat, "started_unix": f"{start_unix:.0f}"}
                    tile_rows = []
                    try:
                        job_ids, images = submit_jobs(build, farm, scenes[cell.scene], cell,
                                                      settings, run_dir, args.job_timeout_s)
                        after = scrape(farm.metrics_port)
                        cpu = {"coordinator": cpu_seconds(farm.coordinator.pid) - cpu0,
                               "workers": sum(cpu_seconds(p.pid) for p in farm.worker_processes)
                               - wcpu0, "wire": farm.wire_bytes() - wire0}
                        summary, tile_rows = summarize(cell, settings, args.threads,
                                                       farm.new_trace_lines(), job_ids, before,
                                                       after, cpu, images)
                        row.update(summary)
                        row["status"] = "ok"
                    except (RuntimeError, OSError, ValueError) as e:
                        failures += 1
                        row["status"] = "error: " + str(e).replace("\n", " ")[:300]
                        print(f"\nloadtest: {cell.key(repeat)}: {row['status']}",
                              file=sys.stderr)
                        farm.new_trace_lines()
                    with open(runs_csv, "a", newline="") as f:
                        csv.DictWriter(f, RUN_COLUMNS).writerow(row)
                    if repeat == 0 and tile_rows:
                        with gzip.open(tiles_path, "at", newline="") as f:
                            writer = csv.writer(f)
                            for t in tile_rows:
                                writer.writerow([cell.key(repeat)] + t)
                    done += 1
            finally:
                farm.close()
    finally:
        shutil.rmtree(work_root, ignore_errors=True)
    progress(done, total, started, skipped, "done")
    if sys.stderr.isatty():
        print(file=sys.stderr)
    left = total - done
    print(f"loadtest: {done - skipped} runs now, {skipped} from before, {left} left "
          f"(budget), {failures} failed; results in {runs_csv}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
